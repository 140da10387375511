add_library(dage_eval metrics.cc report.cc eval.cc)
target_link_libraries(dage_eval PUBLIC dage_scene dage_fusion dage_datasets PRIVATE opencv_imgproc opencv_imgcodecs spdlog::spdlog OpenMP::OpenMP_CXX)
