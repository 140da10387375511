// Ingest: reads a folder of images or a video into the workspace's frames/ folder
// (frames/NNNNN.png at original resolution plus frames/frames.json with names, sizes, EXIF focal).
#pragma once
#include <string>
#include <vector>

#include "scene/frame.h"

namespace dage {

struct IngestOptions {
  int every = 1;                 // keep every N-th video frame (or image)
  int max_frames = 0;            // 0 = all
  bool skip_bad = false;         // skip unreadable files instead of failing
  bool per_frame_camera = false; // allow mixed resolutions (--camera per-frame)
  long long max_pixels = 100'000'000;  // refuse larger images before decoding (pixels)
  int min_side = 16;             // refuse smaller images (pixels)
  std::string glob;              // keep only file names matching this pattern (e.g. "*.color.jpg")
};

struct IngestReport {
  int frames = 0;
  std::vector<std::string> problems;  // one line per skipped or bad file
};

// Lists and validates the input; throws dage::Error listing every problem unless skip_bad.
IngestReport RunIngest(const std::string& input, const std::string& frames_dir, const IngestOptions& opt);

// Reads back what ingest wrote.
std::vector<Frame> LoadFrames(const std::string& frames_dir, bool with_images = true);

}  // namespace dage
