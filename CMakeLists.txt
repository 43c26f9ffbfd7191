cmake_minimum_required(VERSION 3.25)
project(gridleap VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GRIDLEAP_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(GRIDLEAP_TESTS "Build the tests" ON)

if(GRIDLEAP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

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

# Each library lives in its own folder; sources are globbed so adding a file needs no CMake edit.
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
