// Helpers shared by the test programs: paths, temporary folders, synthetic predictions.
#pragma once
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include "datasets/synthetic_scene.h"
#include "scene/frame.h"
#include "scene/prediction.h"

namespace dage::test {

// ../shared next to the source tree (CMake passes the path).
inline std::string SharedDir() { return DAGE_TEST_SHARED_DIR; }
inline std::string DageBinary() { return DAGE_TEST_BINARY; }
inline bool HaveShared(const std::string& rel) { return std::filesystem::exists(SharedDir() + "/" + rel); }

// Skips the current test with a loud message when shared data is absent.
#define DAGE_REQUIRE_SHARED(rel)                                                                         \
  do {                                                                                                   \
    if (!::dage::test::HaveShared(rel)) {                                                                \
      std::fprintf(stderr, "\n*** SKIPPED: %s/%s is absent; this test needs it ***\n\n",                 \
                   ::dage::test::SharedDir().c_str(), std::string(rel).c_str());                         \
      GTEST_SKIP() << "shared data absent: " << rel;                                                     \
    }                                                                                                    \
  } while (0)

// A fresh empty folder under the build's temporary area, removed by the destructor.
class TempDir {
 public:
  explicit TempDir(const std::string& tag);
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& rel) const { return path_ + "/" + rel; }

 private:
  std::string path_;
};

// The same synthetic scene for every test of one program, rendered once into a cached folder.
const SyntheticScene& CachedScene(int width = 320, int height = 240, int frames = 10, Trajectory t = Trajectory::kOrbit);
std::string CachedSceneDir(int width = 320, int height = 240, int frames = 10, Trajectory t = Trajectory::kOrbit);

// A Prediction made from ground truth: pointmaps from the GT depth, GT poses, optionally with
// Gaussian pose noise (rotation in degrees, translation in scene units) and relative depth noise.
Prediction PredictionFromScene(const SyntheticScene& sc, double rot_noise_deg = 0, double trans_noise = 0, double depth_noise_rel = 0,
                               uint32_t seed = 1);

// Frames named 00000.png, 00001.png, ... holding the given RGB images (as ingest names them).
std::vector<Frame> FramesFromImages(const std::vector<cv::Mat>& images);
inline std::vector<Frame> FramesOf(const SyntheticScene& sc) { return FramesFromImages(sc.images); }

// Runs the dage binary with arguments; returns the exit code; output captured into *out.
int RunDage(const std::string& args, std::string* out = nullptr);

// The headless browser the report tests use ("" when none is installed; setup.sh installs
// Debian's chromium).
inline std::string ChromiumBinary() {
  for (const char* c : {"chromium", "chromium-browser", "google-chrome"})
    if (std::system((std::string("command -v ") + c + " > /dev/null 2>&1").c_str()) == 0) return c;
  return "";
}

// A PNG whose header claims w x h pixels but holds no image data (tests refusing before allocating).
void WritePngHeaderOnly(const std::string& path, uint32_t w, uint32_t h);

}  // namespace dage::test
