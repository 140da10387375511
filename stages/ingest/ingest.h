// Ingest: reads a folder of images or a video into the workspace's frames/ folder:
// frames/frames.json with names, sizes, camera ids, EXIF camera and focal, and for photos the
// original file (absolute path and content digest; copied as frames/NNNNN.png only with
// copy_images); a video's frames are stored as frames/NNNNN.png at original resolution.
#pragma once
#include <string>
#include <vector>

#include "export/frames_io.h"
#include "scene/frame.h"
#include "stages/ingest/ingest_options.h"

namespace dage {


struct IngestReport {
  int frames = 0;
  std::vector<std::string> problems;  // one line per skipped or bad file
  std::vector<std::string> ignored;   // files in the input folder that are not images
};

// Lists and validates the input; throws dage::Error listing every problem unless skip_bad.
IngestReport RunIngest(const std::string& input, const std::string& frames_dir, const IngestOptions& opt);


}  // namespace dage
