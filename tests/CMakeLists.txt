find_package(GTest REQUIRED)
include(GoogleTest)
add_library(dage_test_util STATIC test_util.cc)
target_link_libraries(dage_test_util PUBLIC GTest::gtest dage_datasets dage_scene)
target_compile_definitions(dage_test_util PUBLIC DAGE_TEST_SHARED_DIR="${DAGE_SHARED_DIR}" DAGE_TEST_BINARY="$<TARGET_FILE:dage>"
  DAGE_TEST_TMP_DIR="${CMAKE_BINARY_DIR}/test-tmp")

# One program per area; each test case is its own ctest entry.
function(dage_test name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE dage_test_util GTest::gtest_main ${ARGN})
  add_dependencies(${name} dage)
  # One lock per program: its tests share cached scenes/workspaces, so run them one at a time
  # (different programs still run in parallel).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 RESOURCE_LOCK ${name})
endfunction()

dage_test(scene_test)
dage_test(synthetic_test)
dage_test(eval_test dage_eval dage_fusion)
dage_test(pipeline_test)
dage_test(options_key_test dage_pipeline)
dage_test(pose_flow_test dage_pipeline dage_formats)
find_package(exiv2 REQUIRED)
dage_test(ingest_test dage_ingest exiv2lib opencv_videoio)
dage_test(classical_test dage_core_classical dage_eval dage_ingest)
find_package(TinyGLTF REQUIRED)
dage_test(export_test dage_export_stage dage_formats dage_eval dage_fusion TinyGLTF::TinyGLTF)
dage_test(fuse_test dage_fuse dage_mesh dage_refine dage_eval dage_fusion)
dage_test(report_test dage_datasets)
if(DAGE_WITH_TORCH)
  dage_test(dage_net_test dage_net)
endif()
dage_test(reliability_test)
