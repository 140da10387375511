#include "tests/ground_truth_core.h"

#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <random>

#include "base/error.h"
#include "datasets/synthetic_scene.h"
#include "export/npy_io.h"
#include "fusion/alignment.h"

namespace dage {
namespace {

uint32_t HashNames(const std::vector<Frame>& frames, uint32_t seed) {
  uint32_t h = 2166136261u ^ seed;
  for (const auto& f : frames)
    for (char c : f.name) h = (h ^ uint8_t(c)) * 16777619u;
  return h ^ uint32_t(frames.size()) * 2654435761u;
}

Eigen::Matrix3d RandomRotation(std::mt19937& g) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(g), n(g), n(g), n(g));
  return q.normalized().toRotationMatrix();
}

Eigen::Vector3d RandomUnit(std::mt19937& g) {
  std::normal_distribution<double> n;
  return Eigen::Vector3d(n(g), n(g), n(g)).normalized();
}

}  // namespace

ChunkSolver MakeGroundTruthCore(const std::string& dir, const GroundTruthCoreNoise& noise) {
  auto gt = std::make_shared<GroundTruth>(LoadSynthetic(dir, /*with_depth=*/false));
  return [gt, dir, noise](const std::vector<Frame>& frames, const std::vector<int>&, ChunkUnitKind, nlohmann::json* report) {
    std::mt19937 g(HashNames(frames, noise.seed));
    std::uniform_real_distribution<double> u(-1, 1);
    // The chunk's gauge and its drift: rotation and scale about the first camera, translation.
    Sim3 gauge;
    gauge.s = noise.metric ? 1.0 : std::exp(0.7 * u(g));
    gauge.R = RandomRotation(g);
    gauge.t = 2.0 * Eigen::Vector3d(u(g), u(g), u(g));
    const Eigen::Vector3d axis = RandomUnit(g), dir_t = RandomUnit(g);
    const double scale_sign = u(g) < 0 ? -1.0 : 1.0;
    std::normal_distribution<float> n01;
    Prediction p;
    p.core = "ground-truth-test";
    p.scale_is_metric = noise.metric;
    Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < frames.size(); ++k) {
      const int i = gt->Find(frames[k].name);
      if (i < 0) Fail(frames[k].name, "is not in the scene " + dir, "use frames of that scene");
      if (k == 0) pivot = gt->poses[i].t;
      Sim3 drift;
      drift.R = Eigen::AngleAxisd(k * noise.drift_deg_per_frame * M_PI / 180.0, axis).toRotationMatrix();
      drift.s = noise.metric ? 1.0 : 1.0 + scale_sign * noise.scale_drift_per_frame * k;
      drift.t = pivot - drift.s * drift.R * pivot + k * noise.drift_per_frame * dir_t;
      const Sim3 T = gauge * drift;
      // The pose the core gets wrong on its own (the pointmap stays the true one, in that camera).
      Pose P = gt->poses[i];
      std::normal_distribution<double> nj;
      P.R = P.R * Eigen::AngleAxisd(noise.jitter_deg * M_PI / 180.0 * nj(g), RandomUnit(g)).toRotationMatrix();
      P.t += noise.jitter * Eigen::Vector3d(nj(g), nj(g), nj(g));
      FramePrediction fp;
      fp.name = frames[k].name;
      fp.registered = true;
      fp.original_width = frames[k].width;
      fp.original_height = frames[k].height;
      fp.intrinsics = gt->intrinsics[i];
      fp.pose = MovePose(T, P);
      std::string depth_path = gt->image_paths[i];
      depth_path.replace(depth_path.rfind("/images/"), 8, "/depth/");
      depth_path.replace(depth_path.rfind('.'), std::string::npos, ".npy");
      const cv::Mat depth = ReadMatNpy(depth_path);
      fp.points = cv::Mat(depth.size(), CV_32FC3, cv::Scalar::all(NAN));
      fp.confidence = cv::Mat(depth.size(), CV_32F, 0.0f);
      for (int y = 0; y < depth.rows; ++y)
        for (int x = 0; x < depth.cols; ++x) {
          const float z = depth.at<float>(y, x);
          if (!(z > 0)) continue;
          const float zn = z * (1.0f + float(noise.depth_sigma) * n01(g));
          const Eigen::Vector3d ray = fp.intrinsics.UnprojectWithLens(x, y);
          const Eigen::Vector3d X = T.s * zn * ray;
          fp.points.at<cv::Vec3f>(y, x) = cv::Vec3f(float(X.x()), float(X.y()), float(X.z()));
          fp.confidence.at<float>(y, x) = 1.0f;
        }
      p.frames.push_back(std::move(fp));
    }
    if (report) *report = {{"core", "ground-truth-test"}, {"registered", p.frames.size()}};
    return p;
  };
}

}  // namespace dage
