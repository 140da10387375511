// COLMAP 3.8's sparse pipeline as a user runs it (feature_extractor, exhaustive_matcher, mapper;
// CPU), timed as a whole, for benchmarks that compare against it.
#pragma once
#include <string>

namespace dage::bench {

struct ColmapSparseRun {
  double seconds = 0;        // the three commands together
  std::string model_dir;     // the largest model COLMAP wrote ("" when it wrote none)
  int registered = 0;        // images in that model
};

// ws is emptied first; extractor_args are added to feature_extractor (e.g. camera options);
// the commands' output goes to ws/log.txt.
ColmapSparseRun RunColmapSparse(const std::string& image_dir, const std::string& ws, const std::string& extractor_args = "");

}  // namespace dage::bench
