#include "tests/test_util.h"

#include "base/atomic_file.h"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <map>
#include <memory>

namespace dage::test {
namespace fs = std::filesystem;

TempDir::TempDir(const std::string& tag) {
  const fs::path base = fs::path(DAGE_TEST_TMP_DIR);
  fs::create_directories(base);
  static int counter = 0;
  path_ = (base / (tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++))).string();
  fs::remove_all(path_);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  if (!std::getenv("DAGE_KEEP_TEST_DIRS")) fs::remove_all(path_, ec);
}

namespace {
std::string SceneKey(int w, int h, int n, Trajectory t) {
  return std::to_string(w) + "x" + std::to_string(h) + "-" + std::to_string(n) + "-" + std::to_string(int(t));
}
}  // namespace

const SyntheticScene& CachedScene(int w, int h, int n, Trajectory t) {
  static std::map<std::string, std::unique_ptr<SyntheticScene>> cache;
  auto& slot = cache[SceneKey(w, h, n, t)];
  if (!slot) {
    SyntheticOptions o;
    o.width = w;
    o.height = h;
    o.focal = 525.0 * w / 640.0;
    o.num_frames = n;
    o.trajectory = t;
    slot = std::make_unique<SyntheticScene>(GenerateSyntheticScene(o));
  }
  return *slot;
}

std::string CachedSceneDir(int w, int h, int n, Trajectory t) {
  // Shared between the test processes ctest runs in parallel: written aside, then renamed.
  const std::string dir = (fs::path(DAGE_TEST_TMP_DIR) / ("scene-v2-" + SceneKey(w, h, n, t))).string();
  if (!fs::exists(dir + "/cameras.json")) {
    const std::string tmp = dir + ".tmp-" + std::to_string(::getpid());
    WriteSyntheticScene(CachedScene(w, h, n, t), tmp);
    std::error_code ec;
    fs::rename(tmp, dir, ec);
    if (ec) fs::remove_all(tmp, ec);
  }
  return dir;
}

Prediction PredictionFromScene(const SyntheticScene& sc, double rot_deg, double trans, double depth_rel, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> N(0, 1);
  Prediction p;
  p.core = "synthetic";
  p.scale_is_metric = true;
  for (size_t i = 0; i < sc.images.size(); ++i) {
    FramePrediction f;
    char nm[32];
    std::snprintf(nm, sizeof nm, "%05zu.png", i);
    f.name = nm;
    f.registered = true;
    const Intrinsics& K = i < sc.frame_intrinsics.size() ? sc.frame_intrinsics[i] : sc.intrinsics;
    f.intrinsics = K;
    f.original_width = K.width;
    f.original_height = K.height;
    f.pose = sc.poses[i];
    if (rot_deg > 0 || trans > 0) {
      Eigen::Vector3d w(N(rng), N(rng), N(rng));
      w *= rot_deg * M_PI / 180.0;
      if (w.norm() > 0) f.pose.R = f.pose.R * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
      f.pose.t += trans * Eigen::Vector3d(N(rng), N(rng), N(rng));
    }
    const cv::Mat& d = sc.depth[i];
    f.points = cv::Mat(d.size(), CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
    f.confidence = cv::Mat(d.size(), CV_32F, cv::Scalar(0));
    for (int y = 0; y < d.rows; ++y)
      for (int x = 0; x < d.cols; ++x) {
        float z = d.at<float>(y, x);
        if (!(z > 0)) continue;
        if (depth_rel > 0) z *= float(1.0 + depth_rel * N(rng));
        const Eigen::Vector3d r = K.UnprojectWithLens(x, y) * z;
        f.points.at<cv::Vec3f>(y, x) = cv::Vec3f(float(r.x()), float(r.y()), float(r.z()));
        f.confidence.at<float>(y, x) = 1.f;
      }
    p.frames.push_back(std::move(f));
  }
  return p;
}

std::vector<Frame> FramesFromImages(const std::vector<cv::Mat>& imgs) {
  std::vector<Frame> out;
  for (size_t i = 0; i < imgs.size(); ++i) {
    Frame f;
    char nm[32];
    std::snprintf(nm, sizeof nm, "%05zu.png", i);
    f.name = nm;
    f.image = imgs[i];
    f.width = imgs[i].cols;
    f.height = imgs[i].rows;
    out.push_back(f);
  }
  return out;
}

int RunDage(const std::string& args, std::string* out) {
  const std::string cmd = DageBinary() + " " + args + " 2>&1";
  std::FILE* pipe = ::popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  std::array<char, 4096> buf;
  std::string all;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) all.append(buf.data(), n);
  const int status = ::pclose(pipe);
  if (out) *out = all;
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

namespace {
uint32_t Crc32(const std::string& s) {
  uint32_t c = 0xffffffffu;
  for (unsigned char b : s) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return ~c;
}
void PutBe32(std::string& s, uint32_t v) {
  for (int k = 3; k >= 0; --k) s.push_back(char((v >> (8 * k)) & 0xff));
}
}  // namespace

void WritePngHeaderOnly(const std::string& path, uint32_t w, uint32_t h) {
  std::string png("\x89PNG\r\n\x1a\n", 8), ihdr = "IHDR";
  PutBe32(ihdr, w);
  PutBe32(ihdr, h);
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);
  PutBe32(png, 13);
  png += ihdr;
  PutBe32(png, Crc32(ihdr));
  PutBe32(png, 0);
  png += "IEND";
  PutBe32(png, Crc32("IEND"));
  WriteFileAtomically(path, png);
}

}  // namespace dage::test
