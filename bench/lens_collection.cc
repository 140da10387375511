// A user's photo collection made from DTU scan 37 (49 calibrated photos, 1600x1200): a known
// radial lens applied to every photo, a third of them taken by a second camera (downscaled to
// 1200x900, another lens), names shuffled. Reconstructed (sparse) by the classical core, as a
// user's folder would be (one camera per image size, lens model SIMPLE_RADIAL), and by COLMAP
// 3.8 with its defaults on the same files (feature_extractor, exhaustive_matcher, mapper; CPU),
// in one run on one machine. Both scored against the calibration: frames registered, camera-
// centre RMSE after Sim(3) as a share of the cameras' spread (RMS distance to their centroid),
// rotation error, k1 per camera against the applied one, seconds. Prints a Markdown table.
//
//   build/bench/lens_collection [--dtu DIR] [--out DIR] [--no-colmap]
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "base/error.h"
#include "bench/colmap_run.h"
#include "bench/pose_score.h"
#include "datasets/loaders.h"
#include "export/colmap_model.h"
#include "export/image_io.h"
#include "scene/undistortion.h"
#include "stages/core/classical/classical_core.h"
#include "stages/eval/metrics.h"

namespace fs = std::filesystem;
using namespace dage;

namespace {

constexpr double kLensA = -0.08, kLensB = 0.05;  // k1 applied to camera A (full size) and B (0.75x)

struct Score : bench::PoseScore {
  double seconds = 0, k1_a = NAN, k1_b = NAN;
};

double Spread(const std::vector<Pose>& poses) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : poses) c += p.t / double(poses.size());
  double s = 0;
  for (const auto& p : poses) s += (p.t - c).squaredNorm() / double(poses.size());
  return std::sqrt(s);
}

Score ScorePoses(const std::vector<std::string>& names, const std::vector<Pose>& est, const std::map<std::string, int>& truth_index,
                 const GroundTruth& gt) {
  const bench::PoseScore p = bench::ScoreByName(
      names, est, gt.poses,
      [&](const std::string& name) {
        const auto it = truth_index.find(name);
        return it == truth_index.end() ? -1 : it->second;
      },
      Spread(gt.poses));
  Score s;
  static_cast<bench::PoseScore&>(s) = p;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string dtu = std::string(DAGE_BENCH_SHARED_DIR) + "/datasets/dtu-scan37", out = "build/bench-lens-collection";
  bool colmap = true;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--dtu" && a + 1 < argc) dtu = argv[++a];
    else if (arg == "--out" && a + 1 < argc) out = argv[++a];
    else if (arg == "--no-colmap") colmap = false;
  }
  try {
    spdlog::set_level(spdlog::level::warn);
    const GroundTruth gt = LoadGroundTruth(dtu);
    fs::remove_all(out + "/images");
    fs::create_directories(out + "/images");
    std::map<std::string, int> truth_index;
    std::vector<Frame> frames;
    for (size_t i = 0; i < gt.size(); ++i) {
      const bool second = i % 3 == 2;
      cv::Mat img = cv::imread(gt.image_paths[i], cv::IMREAD_COLOR);
      if (img.empty()) Fail(gt.image_paths[i], "cannot be read", "check the dataset");
      Intrinsics lens = gt.intrinsics[i];
      if (second) {
        lens = lens.Rescaled(img.cols * 3 / 4, img.rows * 3 / 4);
        cv::resize(img, img, cv::Size(lens.width, lens.height), 0, 0, cv::INTER_AREA);
      }
      lens.distortion = DistortionModel::kSimpleRadial;
      lens.distortion_params = {second ? kLensB : kLensA};
      char name[32];
      std::snprintf(name, sizeof name, "P%04d.jpg", int((i * 7919 + 17) % 10000));
      const cv::Mat distorted = ImageThroughLens(img, lens, cv::INTER_LINEAR);
      cv::imwrite(out + "/images/" + name, distorted, {cv::IMWRITE_JPEG_QUALITY, 95});
      truth_index[name] = int(i);
    }
    // The folder as ingest reads it: sorted names, one camera per image size.
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(out + "/images")) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    const auto t_read = std::chrono::steady_clock::now();
    for (const auto& f : files) {
      Frame fr;
      fr.name = fs::path(f).filename().string();
      fr.image = ReadImageRgb8(f);
      fr.width = fr.image.cols;
      fr.height = fr.image.rows;
      fr.camera_id = fr.width == 1600 ? 0 : 1;
      frames.push_back(fr);
    }
    const double read_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_read).count();
    ClassicalOptions opt;
    opt.dense = false;
    ClassicalReport rep;
    const auto t0 = std::chrono::steady_clock::now();
    const Prediction p = RunClassicalCore(frames, opt, nullptr, &rep);
    const double ours_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() + read_s;
    std::vector<std::string> names;
    std::vector<Pose> poses;
    bench::RegisteredPoses(p, &names, &poses);
    Score ours = ScorePoses(names, poses, truth_index, gt);
    ours.seconds = ours_s;
    for (const auto& f : p.frames)
      if (f.registered && !f.intrinsics.distortion_params.empty()) (f.intrinsics.width == 1600 ? ours.k1_a : ours.k1_b) = f.intrinsics.distortion_params[0];
    Score theirs;
    if (colmap) {
      const bench::ColmapSparseRun run = bench::RunColmapSparse(out + "/images", out + "/colmap");
      theirs.seconds = run.seconds;
      if (!run.model_dir.empty()) {
        const GroundTruth m = LoadColmapModel(run.model_dir);
        theirs = ScorePoses(m.names, m.poses, truth_index, gt);
        theirs.seconds = run.seconds;
        // COLMAP gives every image its own camera by default: the median k1 per image size.
        std::vector<double> ka, kb;
        for (size_t i = 0; i < m.size(); ++i)
          if (!m.intrinsics[i].distortion_params.empty()) (m.intrinsics[i].width == 1600 ? ka : kb).push_back(m.intrinsics[i].distortion_params[0]);
        auto median = [](std::vector<double> v) { if (v.empty()) return double(NAN); std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end()); return v[v.size() / 2]; };
        theirs.k1_a = median(ka);
        theirs.k1_b = median(kb);
      }
    }
    std::printf("applied k1: camera A (1600x1200, %zu images) %.3f, camera B (1200x900, %zu images) %.3f\n\n", gt.size() - gt.size() / 3, kLensA,
                gt.size() / 3, kLensB);
    std::printf("| | registered | centre RMSE / spread | rotation error | k1 A | k1 B | sparse seconds |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    for (const auto& [who, s] : {std::pair<const char*, Score>{"dage classical", ours}, std::pair<const char*, Score>{"COLMAP 3.8", theirs}}) {
      if (!colmap && s.seconds == 0) continue;
      std::printf("| %s | %d/%zu | %.3f %% | %.3f deg | %.4f | %.4f | %.0f |\n", who, s.registered, gt.size(), 100 * s.centre_rmse_rel, s.rotation_deg, s.k1_a, s.k1_b,
                  s.seconds);
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "lens_collection: %s\n", e.what());
    return 2;
  }
  return 0;
}
