add_library(dage_core_classical
  features.cc covariant_features.cc matching.cc reconstruction.cc bundle_adjustment.cc incremental_mapper.cc patch_match.cc patch_match_ncc.cc patch_match_units.cc
  patch_match_views.cc patch_match_filters.cc depth_prior.cc model_checks.cc model_guided_matching.cc retrieval.cc classical_core.cc)
target_link_libraries(dage_core_classical PUBLIC dage_scene dage_datasets dage_undistortion
  PRIVATE dage_formats ${VLFEAT_LIBRARY} opencv_features2d opencv_flann opencv_calib3d Ceres::ceres spdlog::spdlog OpenMP::OpenMP_CXX)
# PatchMatch's cost loop is the classical core's hot spot: -O3 (after the project's -O2).
set_source_files_properties(patch_match.cc patch_match_ncc.cc patch_match_filters.cc PROPERTIES COMPILE_OPTIONS "-O3")
