find_package(TinyGLTF REQUIRED)
add_library(dage_export_stage colmap_builder.cc dense_workspace.cc gltf_writer.cc export_stage.cc)
target_link_libraries(dage_export_stage PUBLIC dage_scene dage_colmap PRIVATE TinyGLTF::TinyGLTF opencv_imgproc opencv_imgcodecs)
