add_library(dage_refine refine.cc refine_stage.cc)
target_link_libraries(dage_refine PUBLIC dage_scene PRIVATE dage_core_classical dage_fusion dage_formats spdlog::spdlog OpenMP::OpenMP_CXX)
