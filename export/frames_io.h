// The ingest stage's output as the later stages read it: frames.json (names, sizes, camera ids,
// EXIF focal) and the NNNNN.png frames beside it.
#pragma once
#include <string>
#include <vector>

#include "scene/frame.h"

namespace dage {

// Reads frames.json in frames_dir (and the images, unless with_images is false). Throws
// dage::Error naming the file when it is malformed.
std::vector<Frame> LoadFrames(const std::string& frames_dir, bool with_images = true);

// The pixels of a frame loaded without its image (checked against the digest and size recorded
// at ingest, as LoadFrames does).
cv::Mat LoadFrameImage(const Frame& frame);

}  // namespace dage
