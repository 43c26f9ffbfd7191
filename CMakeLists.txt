cmake_minimum_required(VERSION 3.25)
project(gridleap VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GRIDLEAP_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(GRIDLEAP_TESTS "Build the tests" ON)
# libFuzzer harnesses (tests/fuzz): needs clang; builds only the parsing libraries they drive.
option(GRIDLEAP_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang) and nothing else" OFF)

if(GRIDLEAP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(GRIDLEAP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "GRIDLEAP_FUZZ needs clang (cmake --preset fuzz)")
  endif()
  # Libraries get the coverage instrumentation; only the harnesses link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Under the sanitizers (deploy/test.sh, CI), targets whose code is templates and I/O (Beast,
# CLI11, JSON, valijson: the net and batch libraries, the CLI, their tests) compile at -O0: their
# -O1 code generation was over half of a CI build, for no test time worth having. The compute
# paths (core, store, image, render and their tests) keep the preset's -O1 (docs/status.md, "CI").
function(gridleap_light_optimise target)
  if(GRIDLEAP_SANITIZE AND CMAKE_BUILD_TYPE STREQUAL "Debug")
    target_compile_options(${target} PRIVATE -O0)
  endif()
endfunction()

find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(glm REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)

set(GRIDLEAP_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
set(GRIDLEAP_VERSION_STRING ${PROJECT_VERSION})

# proto/ compiled in (the server and the fuzz harnesses validate against exactly the files the
# clients are tested with): writes a C++ table of proto/'s schemas, OpenAPI document and frame
# spec to OUT (server/net/embed.cmake).
function(gridleap_embed_proto OUT)
  file(GLOB files CONFIGURE_DEPENDS ${GRIDLEAP_ROOT}/proto/schemas/*.json ${GRIDLEAP_ROOT}/proto/openapi.json
    ${GRIDLEAP_ROOT}/proto/batch-job.schema.json ${GRIDLEAP_ROOT}/proto/frame.md)
  string(REPLACE ";" "|" files_arg "${files}")
  add_custom_command(
    OUTPUT ${OUT}
    COMMAND ${CMAKE_COMMAND} -DOUT=${OUT} -DROOT=${GRIDLEAP_ROOT}/proto
            "-DFILES=${files_arg}" -P ${GRIDLEAP_ROOT}/server/net/embed.cmake
    DEPENDS ${files} ${GRIDLEAP_ROOT}/server/net/embed.cmake
    COMMENT "embedding proto/"
    VERBATIM)
endfunction()

# DIR/batch_schema.h: proto/batch-job.schema.json as a string constant (server/batch/job.cpp).
function(gridleap_batch_schema_header DIR)
  set(schema ${GRIDLEAP_ROOT}/proto/batch-job.schema.json)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${schema})
  file(READ ${schema} GRIDLEAP_BATCH_SCHEMA)
  file(CONFIGURE OUTPUT ${DIR}/batch_schema.h
    CONTENT "#pragma once\n// Generated from proto/batch-job.schema.json by CMake.\nnamespace gridleap::batch {\ninline constexpr const char* kJobSchema = R\"SCHEMA(@GRIDLEAP_BATCH_SCHEMA@)SCHEMA\";\n}\n"
    @ONLY)
endfunction()

# Each library lives in its own folder; sources are globbed so adding a file needs no CMake edit.
if(GRIDLEAP_FUZZ)
  foreach(lib core store image)
    add_subdirectory(server/${lib})
  endforeach()
  add_subdirectory(tests/fuzz)
  return()
endif()
# Every library is part of every build: a missing dependency fails configure.
foreach(lib core store image render batch net cli)
  add_subdirectory(server/${lib})
endforeach()

if(GRIDLEAP_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
