# The data model: cameras, poses, frames, predictions, clouds, meshes (headers) and their JSON.
add_library(dage_scene json_utils.cc)
target_link_libraries(dage_scene PUBLIC dage_base Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json)
# Images and maps resampled through a camera's lens (needs OpenCV's remap).
add_library(dage_undistortion undistortion.cc)
target_link_libraries(dage_undistortion PUBLIC dage_scene opencv_imgproc)
