# One GoogleTest executable per library, mirroring server/.
function(gridleap_test_dir dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  add_executable(test_${dir} ${srcs} ${GRIDLEAP_ROOT}/server/cli/lsan_suppressions.cpp)
  target_include_directories(test_${dir} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_${dir} PRIVATE GTest::gtest GTest::gtest_main ${ARGN})
  target_compile_definitions(test_${dir} PRIVATE
    GRIDLEAP_BIN="$<TARGET_FILE:gridleap>"
    GRIDLEAP_SOURCE_DIR="${GRIDLEAP_ROOT}")
  add_dependencies(test_${dir} gridleap)
  gtest_discover_tests(test_${dir} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  if(dir MATCHES "^(net|batch|cli)$")
    gridleap_light_optimise(test_${dir})
  endif()
endfunction()

foreach(lib core store image render batch net)
  gridleap_test_dir(${lib} gridleap_${lib})
endforeach()
# The renderer's tests build page-table words from the header the shaders share. Every Vulkan
# test runs with both pool layouts: the texel buffer (lavapipe's default) as discovered above,
# and the 3D-image atlas (the layout of GPUs) under the suffix ".atlas".
target_include_directories(test_render PRIVATE ${GRIDLEAP_ROOT}/shaders)
gtest_discover_tests(test_render DISCOVERY_TIMEOUT 60 TEST_SUFFIX .atlas TEST_FILTER "Vulkan*"
  PROPERTIES TIMEOUT 600 ENVIRONMENT "GRIDLEAP_TEST_POOL_LAYOUT=atlas")
# The shader faults of tests/mutation/run.py, each shown to fail a named test (docs/testing.md):
# mutated copies of the texel-buffer shader loaded through GRIDLEAP_VK_SPV, no rebuild.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME mutation_shaders
         COMMAND Python3::Interpreter ${GRIDLEAP_ROOT}/tests/mutation/run.py --build ${CMAKE_BINARY_DIR})
set_tests_properties(mutation_shaders PROPERTIES TIMEOUT 900)
# bench/record.py's table from a sample record (no bench is run).
add_test(NAME bench_record COMMAND Python3::Interpreter ${GRIDLEAP_ROOT}/tests/bench/record_test.py)
# The CLI tests write their bad inputs with the store's format libraries (libtiff, zlib) and
# read the images the commands wrote with the image library.
gridleap_test_dir(cli gridleap_core gridleap_store gridleap_image)

# The clients' suites run against the built binary: node's test runner (frame vectors and the
# headless Chromium test) and pytest (Python client against a live server). deploy/test.sh
# installs their needs first (deploy/install-web.sh, deploy/install-python.sh).
if(EXISTS ${GRIDLEAP_ROOT}/client/web/tests/package.json)
  find_program(NODE_EXE node REQUIRED)
  add_test(NAME web_client COMMAND ${NODE_EXE} --test
           WORKING_DIRECTORY ${GRIDLEAP_ROOT}/client/web/tests)
  set_tests_properties(web_client PROPERTIES TIMEOUT 600
    ENVIRONMENT "GRIDLEAP_BIN=$<TARGET_FILE:gridleap>")
endif()
if(EXISTS ${GRIDLEAP_ROOT}/client/python/pyproject.toml)
  set(GRIDLEAP_PYENV ${GRIDLEAP_ROOT}/build/venv-python CACHE PATH "venv of the Python client's tests")
  add_test(NAME python_client COMMAND ${GRIDLEAP_PYENV}/bin/python -m pytest -q -p no:cacheprovider
           ${GRIDLEAP_ROOT}/client/python/tests)
  set_tests_properties(python_client PROPERTIES TIMEOUT 600
    ENVIRONMENT "GRIDLEAP_BIN=$<TARGET_FILE:gridleap>")
  # deploy/k8s against the Kubernetes schemas (kubernetes-validate) and a real gridleap serve.
  add_test(NAME deploy_k8s COMMAND ${GRIDLEAP_PYENV}/bin/python -m pytest -q -p no:cacheprovider
           ${GRIDLEAP_ROOT}/tests/deploy)
  set_tests_properties(deploy_k8s PROPERTIES TIMEOUT 300
    ENVIRONMENT "GRIDLEAP_BIN=$<TARGET_FILE:gridleap>")
endif()
