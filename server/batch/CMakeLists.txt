# Batch jobs: camera paths, job parsing (validated against proto/batch-job.schema.json, which is
# embedded at configure time), the manifest and the frame loop that writes sequences to disk.
file(GLOB BATCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
gridleap_batch_schema_header(${CMAKE_CURRENT_BINARY_DIR}/gen)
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
