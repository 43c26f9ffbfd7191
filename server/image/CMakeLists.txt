file(GLOB IMAGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gridleap_image STATIC ${IMAGE_SOURCES})
find_package(OpenEXR REQUIRED)
pkg_check_modules(SPNG REQUIRED IMPORTED_TARGET spng)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
target_link_libraries(gridleap_image PUBLIC gridleap_core
  PRIVATE OpenEXR::OpenEXR PkgConfig::SPNG PkgConfig::TURBOJPEG)
