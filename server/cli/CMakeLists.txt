# One thin file per subcommand, compiled straight into the executable so each registers itself.
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(gridleap ${CLI_SOURCES})
target_link_libraries(gridleap PRIVATE gridleap_core gridleap_store gridleap_image gridleap_render
  gridleap_batch gridleap_net CLI11::CLI11)
gridleap_light_optimise(gridleap)
