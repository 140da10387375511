find_package(GTest REQUIRED)
include(GoogleTest)
add_library(dage_test_util STATIC test_util.cc)
target_link_libraries(dage_test_util PUBLIC GTest::gtest dage_datasets dage_scene)
target_compile_definitions(dage_test_util PUBLIC DAGE_TEST_SHARED_DIR="${DAGE_SHARED_DIR}" DAGE_TEST_BINARY="$<TARGET_FILE:dage>"
  DAGE_TEST_TMP_DIR="${CMAKE_BINARY_DIR}/test-tmp" DAGE_TEST_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# One program per area; each test case is its own ctest entry, labelled with its tier:
#   unit         the maths and the formats, seconds
#   integration  stages and the pipeline on synthetic scenes (exact ground truth)
#   real-data    ../shared/datasets and the golden tensors
#   slow         too slow for every run (ctest -L slow; the DISABLED_ GoogleTest cases)
# test.sh runs unit, integration and real-data (and the fuzz tier) and prints each tier's time.
# REAL_DATA names the test suites of a program that read ../shared (they get that label).
function(dage_test name)
  cmake_parse_arguments(T "" "TIER" "REAL_DATA;LIBS" ${ARGN})
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE dage_test_util GTest::gtest_main ${T_LIBS})
  add_dependencies(${name} dage)
  # One lock per program: its tests share cached scenes/workspaces, so run them one at a time
  # (different programs still run in parallel).
  set(props TIMEOUT 900 RESOURCE_LOCK ${name})
  if(T_REAL_DATA)
    list(JOIN T_REAL_DATA ".*:" real)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${real}.*" PROPERTIES ${props} LABELS ${T_TIER})
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "${real}.*" PROPERTIES ${props} LABELS real-data)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${props} LABELS ${T_TIER})
  endif()
  # The DISABLED_ cases of the program, as the slow tier.
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cc src)
  string(FIND "${src}" "DISABLED_" has_disabled)
  if(NOT has_disabled EQUAL -1)
    add_test(NAME ${name}.slow COMMAND ${name} --gtest_also_run_disabled_tests --gtest_filter=*DISABLED_*)
    set_tests_properties(${name}.slow PROPERTIES ${props} LABELS slow)
  endif()
endfunction()

find_library(LIBZIP_LIBRARY zip REQUIRED)
dage_test(scene_test TIER unit LIBS ${LIBZIP_LIBRARY})
dage_test(synthetic_test TIER unit)
dage_test(eval_test TIER unit LIBS dage_eval dage_fusion)
dage_test(pipeline_test TIER integration)
dage_test(options_key_test TIER integration LIBS dage_pipeline)
dage_test(pose_flow_test TIER integration LIBS dage_pipeline dage_formats)
find_package(exiv2 REQUIRED)
dage_test(ingest_test TIER integration LIBS dage_ingest exiv2lib opencv_videoio)
dage_test(patch_match_test TIER integration LIBS dage_core_classical dage_eval dage_formats)
dage_test(model_checks_test TIER unit LIBS dage_core_classical)
dage_test(classical_test TIER integration REAL_DATA ClassicalReal Real/ClassicalRobovision LIBS dage_core_classical dage_eval dage_ingest)
find_package(TinyGLTF REQUIRED)
dage_test(export_test TIER integration LIBS dage_export_stage dage_formats dage_eval dage_fusion TinyGLTF::TinyGLTF)
dage_test(fuse_test TIER integration LIBS dage_fuse dage_mesh dage_refine dage_eval dage_fusion)
dage_test(report_test TIER integration LIBS dage_datasets)
if(DAGE_WITH_TORCH)
  dage_test(dage_net_test TIER real-data LIBS dage_net)
endif()
dage_test(reliability_test TIER integration)
