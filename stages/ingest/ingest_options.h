// Options of the ingest stage.
#pragma once
#include <string>

#include "base/options_model.h"

namespace dage {

struct IngestOptions {
  std::string input;
  int every = 1;
  int max_frames = 0;
  bool skip_bad = false;
  std::string camera = "auto";
  long long max_pixels = 100'000'000;
  int min_side = 16;
  std::string glob;
  bool copy_images = false;
  template <class V> void Visit(V&& v) {
    DAGE_OPTION(input, "path", "Folder of images or a video file");
    DAGE_OPTION(every, "count", "Keep every N-th video frame (or image)");
    DAGE_OPTION(max_frames, "count", "Use at most this many frames (0: all)");
    DAGE_OPTION(skip_bad, "", "Skip unreadable files instead of failing");
    DAGE_OPTION(camera, "auto|single|per-folder|per-image",
                "Which frames share one camera: auto (as COLMAP: same EXIF make, model, focal and image size), single (all; one size), per-folder (images in subfolders), per-image");
    DAGE_OPTION(max_pixels, "px", "Refuse larger images before decoding");
    DAGE_OPTION(min_side, "px", "Refuse images with a shorter side");
    DAGE_OPTION(copy_images, "", "Copy photos into the workspace as PNG (default: refer to the originals by path and content digest; video frames are always stored)");
    DAGE_OPTION(glob, "pattern", "Keep only file names matching this pattern (e.g. *.color.jpg)");
  }
  // The grouping named by `camera`.
  enum class Grouping { kAuto, kSingle, kPerFolder, kPerImage };
  Grouping CameraGrouping() const;
  bool PerFrameCamera() const { return CameraGrouping() == Grouping::kPerImage; }
};

}  // namespace dage
