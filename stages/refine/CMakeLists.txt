add_library(dage_refine refine.cc)
target_link_libraries(dage_refine PUBLIC dage_scene PRIVATE dage_core_classical dage_fusion spdlog::spdlog OpenMP::OpenMP_CXX)
