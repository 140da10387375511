add_library(dage_fuse fuse.cc fuse_stage.cc)
target_link_libraries(dage_fuse PUBLIC dage_scene PRIVATE dage_fusion dage_formats opencv_imgproc opencv_imgcodecs spdlog::spdlog OpenMP::OpenMP_CXX)
