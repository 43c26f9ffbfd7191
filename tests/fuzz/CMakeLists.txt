# libFuzzer harnesses (GRIDLEAP_FUZZ, preset `fuzz`; tests/fuzz/run.sh runs them). The stream
# protocol and the batch job parser are compiled here from their sources, without the server
# and the renderer they live beside (Vulkan, Beast): only the parsers the harnesses drive.
set(PROTO_EMBED ${CMAKE_CURRENT_BINARY_DIR}/proto_embed.cpp)
gridleap_embed_proto(${PROTO_EMBED})
add_library(gridleap_fuzz_protocol STATIC ${GRIDLEAP_ROOT}/server/net/protocol.cpp ${PROTO_EMBED})
target_link_libraries(gridleap_fuzz_protocol PUBLIC gridleap_core)

# The one parser of render parameters, which the render body and batch jobs go through.
add_library(gridleap_fuzz_params STATIC ${GRIDLEAP_ROOT}/server/render/render_params.cpp)
target_link_libraries(gridleap_fuzz_params PUBLIC gridleap_core)

gridleap_batch_schema_header(${CMAKE_CURRENT_BINARY_DIR}/gen)
add_library(gridleap_fuzz_job STATIC ${GRIDLEAP_ROOT}/server/batch/job.cpp)
target_include_directories(gridleap_fuzz_job PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/gen)
target_link_libraries(gridleap_fuzz_job PUBLIC gridleap_fuzz_params gridleap_core gridleap_image gridleap_store)

function(gridleap_fuzzer name)
  add_executable(fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/lsan_suppressions.cpp)
  target_link_libraries(fuzz_${name} PRIVATE ${ARGN})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endfunction()

foreach(reader raw nrrd nifti tiff glstore)
  gridleap_fuzzer(${reader} gridleap_store)
endforeach()
gridleap_fuzzer(core_json gridleap_core)
gridleap_fuzzer(frame gridleap_fuzz_protocol)
gridleap_fuzzer(stream_message gridleap_fuzz_protocol)
gridleap_fuzzer(render_request gridleap_fuzz_protocol gridleap_fuzz_params gridleap_image)
gridleap_fuzzer(batch_job gridleap_fuzz_job)
