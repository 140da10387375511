add_library(dage_chunks chunk_plan.cc chunk_alignment.cc pose_graph.cc loop_closure.cc chunked_run.cc)
target_link_libraries(dage_chunks PUBLIC dage_scene dage_fusion PRIVATE dage_base dage_formats dage_core_classical Ceres::ceres spdlog::spdlog OpenMP::OpenMP_CXX)
