# The Vulkan renderer, its CPU reference, and the frame loop. Shaders in shaders/ compile to
# SPIR-V at build time (with depfiles, so an edited include rebuilds) and are embedded.
find_package(Vulkan REQUIRED)
find_program(GLSLANG glslangValidator REQUIRED)
file(GLOB SHADER_SOURCES CONFIGURE_DEPENDS ${GRIDLEAP_ROOT}/shaders/*.comp)
set(SPV_DIR ${CMAKE_CURRENT_BINARY_DIR}/spv)
file(MAKE_DIRECTORY ${SPV_DIR})
set(SPV_HEADERS)
foreach(src ${SHADER_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  set(out ${SPV_DIR}/${name}_spv.h)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${GLSLANG} --target-env vulkan1.2 -I${GRIDLEAP_ROOT}/shaders -I${GRIDLEAP_ROOT}/server
            --depfile ${out}.d --vn ${name}_spv -o ${out} ${src}
    DEPENDS ${src}
    DEPFILE ${out}.d
    COMMENT "glslang ${name}.comp"
    VERBATIM)
  list(APPEND SPV_HEADERS ${out})
endforeach()
add_custom_target(gridleap_shaders DEPENDS ${SPV_HEADERS})

file(GLOB RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gridleap_render STATIC ${RENDER_SOURCES} ${SPV_HEADERS})
add_dependencies(gridleap_render gridleap_shaders)
target_include_directories(gridleap_render PUBLIC ${GRIDLEAP_ROOT}/server PRIVATE ${SPV_DIR} ${GRIDLEAP_ROOT}/shaders)
target_link_libraries(gridleap_render PUBLIC gridleap_store gridleap_core PRIVATE Vulkan::Vulkan)
