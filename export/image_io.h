// Image reading for every input kind: jpg/png/tiff, 8 or 16 bit, grey, RGB or RGBA, EXIF
// orientation applied, and the header checked (size, EXIF focal) before any pixel is decoded.
#pragma once
#include <opencv2/core.hpp>
#include <optional>
#include <string>

namespace dage {

struct ImageHeader {
  int width = 0, height = 0;               // as stored (before EXIF orientation)
  int orientation = 1;                     // EXIF orientation tag (1 = upright)
  std::optional<double> focal_mm, focal_35mm;
  std::string camera_make, camera_model;   // EXIF Make and Model ("" when absent)
  std::optional<double> focal_plane_px_per_mm;  // EXIF FocalPlaneXResolution in pixels per mm
};

// Reads only the header and EXIF (exiv2). Throws dage::Error naming the file when it is not a
// readable image.
ImageHeader ReadImageHeader(const std::string& path);
// Decodes to 8-bit RGB (CV_8UC3), EXIF orientation applied. Throws dage::Error on corrupt data.
cv::Mat ReadImageRgb8(const std::string& path);
bool HasImageExtension(const std::string& path);
bool HasVideoExtension(const std::string& path);

}  // namespace dage
