// One input frame: name, original size, 8-bit RGB image, EXIF focal when present.
#pragma once
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace dage {

struct Frame {
  std::string name;        // file name of the source image (or video name + index)
  int width = 0;           // original width in pixels
  int height = 0;          // original height in pixels
  int camera_id = 0;       // frames with one id share one camera (intrinsics)
  cv::Mat image;           // CV_8UC3, RGB order, EXIF orientation applied
  std::optional<double> focal_mm;          // EXIF FocalLength
  std::optional<double> focal_35mm;        // EXIF FocalLengthIn35mmFilm
  std::string exif_camera;                 // EXIF Make and Model, "" when absent
  bool from_video = false;                 // a frame of a video (ordered in time), not a photo
  std::optional<double> focal_plane_px_per_mm;  // EXIF FocalPlaneXResolution (sensor pixels per mm)
  // Where the image is read from (a stored frame or the original photo) and, for an original,
  // its content digest at ingest, so the pixels can be loaded later (LoadFrameImage) instead of
  // holding every image of a long sequence in memory.
  std::string image_path, image_digest;
  // Focal length in pixels implied by EXIF: the 35 mm equivalent over a 36 mm wide frame, else the
  // focal in mm times the sensor's pixels per mm; 0 when EXIF has neither.
  double ExifFocalPixels() const {
    if (focal_35mm && *focal_35mm > 0) return *focal_35mm / 36.0 * std::max(width, height);
    if (focal_mm && focal_plane_px_per_mm && *focal_mm > 0 && *focal_plane_px_per_mm > 0) return *focal_mm * *focal_plane_px_per_mm;
    return 0.0;
  }
};

// True when ingest gave the frames more than one camera id (they do not share one camera).
inline bool FramesHaveSeveralCameras(const std::vector<Frame>& frames) {
  for (const auto& f : frames)
    if (f.camera_id != frames.front().camera_id) return true;
  return false;
}

}  // namespace dage
