add_library(dage_eval metrics.cc report.cc eval.cc)
target_link_libraries(dage_eval PUBLIC dage_scene dage_fusion dage_datasets PRIVATE dage_formats opencv_imgproc opencv_imgcodecs spdlog::spdlog OpenMP::OpenMP_CXX)
add_library(dage_eval_stage eval_stage.cc)
target_link_libraries(dage_eval_stage PUBLIC dage_base PRIVATE dage_eval dage_formats dage_datasets spdlog::spdlog)
