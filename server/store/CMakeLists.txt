file(GLOB STORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gridleap_store STATIC ${STORE_SOURCES})
# Debian bookworm's NIFTIConfig.cmake names /usr/lib/libznz.so.3.0.0, but the libraries live in
# the multiarch folder: find them directly instead of through find_package(NIFTI).
find_library(NIFTIIO_LIB niftiio REQUIRED)
find_library(ZNZ_LIB znz REQUIRED)
find_path(NIFTI_INCLUDE_DIR nifti1_io.h PATH_SUFFIXES nifti REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(TIFF REQUIRED IMPORTED_TARGET libtiff-4)
pkg_check_modules(BLOSC REQUIRED IMPORTED_TARGET blosc)
find_package(ZLIB REQUIRED)
pkg_check_modules(CURL REQUIRED IMPORTED_TARGET libcurl)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_library(TEEM_LIB teem REQUIRED)
target_include_directories(gridleap_store PRIVATE ${NIFTI_INCLUDE_DIR})
target_link_libraries(gridleap_store PUBLIC gridleap_core
  PRIVATE PkgConfig::LZ4 PkgConfig::ZSTD PkgConfig::TIFF PkgConfig::BLOSC PkgConfig::CURL OpenSSL::Crypto ZLIB::ZLIB ${NIFTIIO_LIB} ${ZNZ_LIB} ${TEEM_LIB})
