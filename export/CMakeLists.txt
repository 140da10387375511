add_library(dage_colmap colmap_model.cc)
target_link_libraries(dage_colmap PUBLIC dage_scene)
