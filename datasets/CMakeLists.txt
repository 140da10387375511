add_library(dage_datasets synthetic_scene.cc loaders.cc colmap_loader.cc)
target_link_libraries(dage_datasets PUBLIC dage_scene PRIVATE dage_colmap OpenMP::OpenMP_CXX)
