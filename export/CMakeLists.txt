# File formats, one file each: COLMAP model, PLY/OBJ, npy, safetensors, glTF, Bundler, images,
# and the workspace's own prediction and frames files. Readers here are the fuzz targets' library.
find_package(exiv2 REQUIRED)
find_package(TinyGLTF REQUIRED)
add_library(dage_formats colmap_model.cc npy_io.cc ply_io.cc image_io.cc prediction_io.cc frames_io.cc safetensors.cc gltf.cc bundler.cc npz_io.cc)
find_library(LIBZIP_LIBRARY zip REQUIRED)
find_path(LIBZIP_INCLUDE_DIR zip.h REQUIRED)
target_include_directories(dage_formats SYSTEM PRIVATE ${LIBZIP_INCLUDE_DIR})
target_link_libraries(dage_formats PUBLIC dage_scene opencv_imgcodecs PRIVATE opencv_imgproc exiv2lib TinyGLTF::TinyGLTF ${LIBZIP_LIBRARY})
