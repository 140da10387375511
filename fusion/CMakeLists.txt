find_package(MPI QUIET COMPONENTS C)  # VTK (pulled in by PCL on Debian) names MPI::MPI_C
find_package(PCL REQUIRED COMPONENTS common kdtree search filters features registration)
add_library(dage_fusion alignment.cc cloud_ops.cc)
target_include_directories(dage_fusion SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(dage_fusion PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(dage_fusion PUBLIC dage_scene PRIVATE ${PCL_LIBRARIES} OpenMP::OpenMP_CXX)
