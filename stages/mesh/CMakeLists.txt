find_package(CGAL REQUIRED)
add_library(dage_mesh mesh.cc grid_mesh.cc)
target_link_libraries(dage_mesh PUBLIC dage_scene PRIVATE dage_fusion CGAL::CGAL spdlog::spdlog)
