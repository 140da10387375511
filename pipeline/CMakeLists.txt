add_library(dage_progress progress.cc)
target_link_libraries(dage_progress PUBLIC dage_scene)
add_library(dage_pipeline workspace.cc pipeline.cc commands.cc)
target_link_libraries(dage_pipeline PUBLIC dage_scene dage_progress dage_datasets dage_ingest dage_core_classical dage_core_dage dage_refine dage_fuse dage_mesh dage_export_stage dage_eval
  PRIVATE spdlog::spdlog OpenMP::OpenMP_CXX)
add_executable(dage main.cc)
set_target_properties(dage PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(dage PRIVATE dage_pipeline CLI11::CLI11 spdlog::spdlog OpenMP::OpenMP_CXX Ceres::ceres)
