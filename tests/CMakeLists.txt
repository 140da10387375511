find_package(GTest REQUIRED)
include(GoogleTest)
add_library(dage_test_util STATIC test_util.cc)
target_link_libraries(dage_test_util PUBLIC GTest::gtest dage_datasets dage_scene)
target_compile_definitions(dage_test_util PUBLIC DAGE_TEST_SHARED_DIR="${DAGE_SHARED_DIR}" DAGE_TEST_BINARY="$<TARGET_FILE:dage>")

# One program per area; each test case is its own ctest entry.
function(dage_test name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE dage_test_util GTest::gtest_main ${ARGN})
  add_dependencies(${name} dage)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endfunction()

dage_test(scene_test)
dage_test(synthetic_test)
dage_test(eval_test dage_eval dage_fusion)
