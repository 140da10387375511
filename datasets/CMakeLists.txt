add_library(dage_datasets synthetic_scene.cc loaders.cc colmap_loader.cc robovision_loader.cc intrinsics_spec.cc)
target_link_libraries(dage_datasets PUBLIC dage_scene dage_formats PRIVATE OpenMP::OpenMP_CXX opencv_calib3d)
