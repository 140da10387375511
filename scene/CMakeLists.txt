find_package(exiv2 REQUIRED)
add_library(dage_scene
  atomic_file.cc sha256.cc npy_io.cc json_utils.cc prediction_io.cc ply_io.cc image_io.cc)
target_link_libraries(dage_scene PUBLIC Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json
  PRIVATE exiv2lib)
