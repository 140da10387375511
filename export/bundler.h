// Bundler v0.3 (bundle.out, list.txt, images/) for MeshLab and other Bundler readers.
#pragma once
#include <map>
#include <string>

#include "export/colmap_model.h"

namespace dage {

// The file name an image gets under images/: its own when its extension is an image format,
// else the name with ".png" added.
std::string BundlerImageName(const std::string& name);

// Writes dir/bundle.out, dir/list.txt and dir/images/ (from frame_files: image name -> an image
// file of that frame, re-encoded in the format the name says).
void WriteBundler(const std::string& dir, const ColmapModel& model, const std::map<std::string, std::string>& frame_files);

}  // namespace dage
