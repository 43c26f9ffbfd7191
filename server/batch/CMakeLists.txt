# Batch jobs: camera paths, job parsing (validated against proto/batch-job.schema.json, which is
# embedded at configure time), the manifest and the frame loop that writes sequences to disk.
file(GLOB BATCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
set(SCHEMA_FILE ${GRIDLEAP_ROOT}/proto/batch-job.schema.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${SCHEMA_FILE})
file(READ ${SCHEMA_FILE} GRIDLEAP_BATCH_SCHEMA)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/gen/batch_schema.h
  CONTENT "#pragma once\n// Generated from proto/batch-job.schema.json by CMake.\nnamespace gridleap::batch {\ninline constexpr const char* kJobSchema = R\"SCHEMA(@GRIDLEAP_BATCH_SCHEMA@)SCHEMA\";\n}\n"
  @ONLY)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(gridleap_batch STATIC ${BATCH_SOURCES})
target_include_directories(gridleap_batch PUBLIC ${GRIDLEAP_ROOT}/server
  PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/gen)
target_link_libraries(gridleap_batch PUBLIC gridleap_render gridleap_image gridleap_store gridleap_core
  PRIVATE OpenSSL::Crypto)
# Frames are EXR files: what links batch (its tests read frames back) gets the OpenEXR headers.
find_package(OpenEXR REQUIRED)
target_link_libraries(gridleap_batch INTERFACE OpenEXR::OpenEXR)
gridleap_light_optimise(gridleap_batch)
