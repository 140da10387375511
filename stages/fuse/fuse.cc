#include "stages/fuse/fuse.h"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "fusion/cloud_ops.h"
#include "scene/pointmap_lookup.h"
#include "base/atomic_file.h"
#include "base/path_exists.h"
#include "base/progress.h"
#include "base/raw_bytes.h"
#include "base/error.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

// Pixels kept by confidence, edge and mask tests.
cv::Mat KeepMask(const FramePrediction& f, const FuseOptions& opt, const cv::Mat& user_mask) {
  const int H = f.points.rows, W = f.points.cols;
  cv::Mat keep(H, W, CV_8U, cv::Scalar(0));
  double thr = opt.conf_threshold;
  if (opt.conf_percentile >= 0) {
    std::vector<float> c;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (f.confidence.at<float>(y, x) > 0 && ValidMapPoint(f.points.at<cv::Vec3f>(y, x))) c.push_back(f.confidence.at<float>(y, x));
    if (!c.empty()) {
      const size_t k = std::min(c.size() - 1, size_t(opt.conf_percentile / 100.0 * c.size()));
      std::nth_element(c.begin(), c.begin() + k, c.end());
      thr = c[k];
    }
  }
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const cv::Vec3f p = f.points.at<cv::Vec3f>(y, x);
      const float c = f.confidence.at<float>(y, x);
      if (!ValidMapPoint(p) || !(c > 0) || c < thr) continue;
      if (!user_mask.empty() && user_mask.at<uchar>(y, x) == 0) continue;
      // Depth discontinuity: the second difference of inverse depth (zero on any plane, however
      // slanted) is large against the pixel's own inverse depth.
      bool edge = false;
      const float inv = 1.f / p[2];
      for (const auto& o : {std::pair<int, int>{1, 0}, {0, 1}}) {
        const int xa = x - o.first, ya = y - o.second, xb = x + o.first, yb = y + o.second;
        if (xa < 0 || ya < 0 || xb >= W || yb >= H) continue;
        const cv::Vec3f a = f.points.at<cv::Vec3f>(ya, xa), b = f.points.at<cv::Vec3f>(yb, xb);
        if (!ValidMapPoint(a) || !ValidMapPoint(b)) { edge = true; continue; }
        if (std::abs(1.f / a[2] + 1.f / b[2] - 2.f * inv) > opt.edge_rel_depth * inv) edge = true;
      }
      if (!edge) keep.at<uchar>(y, x) = 1;
    }
  return keep;
}

// Normal of the pointmap surface at (x, y) from central differences, facing the camera.
Eigen::Vector3f PixelNormal(const cv::Mat& P, int x, int y) {
  const int W = P.cols, H = P.rows;
  const cv::Vec3f a = P.at<cv::Vec3f>(y, std::min(W - 1, x + 1)), b = P.at<cv::Vec3f>(y, std::max(0, x - 1));
  const cv::Vec3f c = P.at<cv::Vec3f>(std::min(H - 1, y + 1), x), d = P.at<cv::Vec3f>(std::max(0, y - 1), x);
  if (!ValidMapPoint(a) || !ValidMapPoint(b) || !ValidMapPoint(c) || !ValidMapPoint(d)) return Eigen::Vector3f::Zero();
  const Eigen::Vector3f dx(a[0] - b[0], a[1] - b[1], a[2] - b[2]), dy(c[0] - d[0], c[1] - d[1], c[2] - d[2]);
  Eigen::Vector3f n = dx.cross(dy);
  if (n.norm() < 1e-12f) return Eigen::Vector3f::Zero();
  n.normalize();
  const cv::Vec3f p = P.at<cv::Vec3f>(y, x);
  if (n.dot(Eigen::Vector3f(p[0], p[1], p[2])) > 0) n = -n;
  return n;
}

// A frame's share of the cloud and the count of its pixels past the confidence and edge masks.
struct FrameShare {
  PointCloud cloud;
  uint64_t after_confidence = 0;
};

std::string SharePath(const std::string& unit_dir, int i) { return unit_dir + "/frames/" + std::to_string(i) + ".bin"; }

void WriteShare(const std::string& path, const FrameShare& f) {
  RawBytesWriter b;
  b.PutVector(f.cloud.points), b.PutVector(f.cloud.normals), b.PutVector(f.cloud.colors), b.PutVector(f.cloud.confidence);
  b.Put(f.after_confidence);
  WriteFileAtomically(path, b.str());
}

FrameShare ReadShare(const std::string& path) {
  RawBytesReader r(ReadFile(path), path);
  FrameShare f;
  f.cloud.points = r.GetVector<Eigen::Vector3f>();
  f.cloud.normals = r.GetVector<Eigen::Vector3f>();
  f.cloud.colors = r.GetVector<std::array<uint8_t, 3>>();
  f.cloud.confidence = r.GetVector<float>();
  f.after_confidence = r.Get<uint64_t>();
  r.End();
  return f;
}

}  // namespace

PointCloud FusePrediction(const std::vector<Frame>& frames, Prediction& pred, const FuseOptions& opt, FuseReport* report,
                          const std::string& unit_dir, const std::vector<int>* only) {
  FuseReport rep;
  const int n = int(pred.frames.size());
  const double s = pred.metric_scale;
  // Frames with a pointmap: the candidates for every frame's consistency test.
  std::vector<char> has_map(n, 0);
  for (int i = 0; i < n; ++i) has_map[i] = pred.frames[i].registered && !pred.frames[i].points.empty();
  std::vector<int> todo;
  if (only) {
    for (int i : *only)
      if (i >= 0 && i < n) todo.push_back(i);
  } else {
    for (int i = 0; i < n; ++i) todo.push_back(i);
  }
  for (int i : todo) {
    const auto& f = pred.frames[i];
    if (!has_map[i]) continue;
    for (int y = 0; y < f.points.rows; ++y)
      for (int x = 0; x < f.points.cols; ++x) rep.input_points += ValidMapPoint(f.points.at<cv::Vec3f>(y, x)) && f.confidence.at<float>(y, x) > 0;
  }
  // Neighbours for the consistency test: frames with the closest centres and similar view directions.
  auto neighbours = [&](int i) {
    std::vector<std::pair<double, int>> c;
    for (int j = 0; j < n; ++j) {
      if (j == i || !has_map[j]) continue;
      const double d = (pred.frames[j].pose.t - pred.frames[i].pose.t).norm();
      const double dir = pred.frames[j].pose.R.col(2).dot(pred.frames[i].pose.R.col(2));
      if (dir < 0.0) continue;
      c.emplace_back(d / (0.5 + dir), j);
    }
    std::sort(c.begin(), c.end());
    std::vector<int> out;
    for (size_t k = 0; k < std::min<size_t>(c.size(), size_t(std::max(0, opt.consistency_neighbours))); ++k) out.push_back(c[k].second);
    return out;
  };
  std::vector<PointCloud> per_frame(n);
  Progress prog("fuse", int(todo.size()));
  for (int i : todo) {
    auto& f = pred.frames[i];
    Progress::ThrowIfInterrupted("fusion");
    const std::string share_path = unit_dir.empty() ? "" : SharePath(unit_dir, i);
    if (!share_path.empty() && PathExists(share_path)) {
      FrameShare share = ReadShare(share_path);
      per_frame[i] = std::move(share.cloud);
      rep.after_confidence += share.after_confidence;
      rep.after_consistency += per_frame[i].size();
      prog.Tick();
      continue;
    }
    // Only a work unit writes its shares: in one process they would be gigabytes of pointmap-sized
    // files for work that is quick to redo.
    if (!has_map[i]) {
      if (only && !share_path.empty()) WriteShare(share_path, {});
      prog.Tick();
      continue;
    }
    // The frame's confidence, edge and user masks, and its colours at the map's size.
    cv::Mat user_mask, colours;
    if (!opt.mask_dir.empty()) {
      const std::string mp = opt.mask_dir + "/" + fs::path(f.name).stem().string() + ".png";
      if (fs::exists(mp)) {
        user_mask = cv::imread(mp, cv::IMREAD_GRAYSCALE);
        if (user_mask.empty()) Fail(mp, "mask cannot be decoded", "give 8-bit PNG masks (0 = drop)");
        cv::resize(user_mask, user_mask, f.points.size(), 0, 0, cv::INTER_NEAREST);
      }
    }
    const cv::Mat keep = KeepMask(f, opt, user_mask);
    if (i < int(frames.size()) && !frames[i].image.empty()) cv::resize(frames[i].image, colours, f.points.size(), 0, 0, cv::INTER_AREA);
    const auto nbs = neighbours(i);
    PointCloud& pc = per_frame[i];
    const int H = f.points.rows, W = f.points.cols;
    size_t kept_conf = 0;
    const int stride = std::max(1, int(std::ceil(std::sqrt(double(H) * W / opt.max_points_per_frame))));
    for (int y = 0; y < H; y += stride)
      for (int x = 0; x < W; x += stride) {
        if (!keep.at<uchar>(y, x)) continue;
        ++kept_conf;
        const cv::Vec3f p = f.points.at<cv::Vec3f>(y, x);
        const Eigen::Vector3d Xc(p[0], p[1], p[2]);
        const Eigen::Vector3d Xw = f.pose.R * (s * Xc) + s * f.pose.t;
        if (opt.min_consistent_views > 0) {
          int agree = 0;
          for (int j : nbs) {
            PointmapSample sj;
            if (SamplePointmap(pred.frames[j], Xw / s, &sj) && PointmapAgrees(sj, opt.consistency_rel_depth, true)) ++agree;
            if (agree >= opt.min_consistent_views) break;
          }
          if (agree < opt.min_consistent_views) continue;
        }
        pc.points.push_back(Xw.cast<float>());
        const Eigen::Vector3f nc = PixelNormal(f.points, x, y);
        pc.normals.push_back((f.pose.R.cast<float>() * nc));
        pc.confidence.push_back(f.confidence.at<float>(y, x));
        if (!colours.empty()) {
          const cv::Vec3b c = colours.at<cv::Vec3b>(y, x);
          pc.colors.push_back({c[0], c[1], c[2]});
        } else {
          pc.colors.push_back({160, 160, 160});
        }
      }
    rep.after_confidence += kept_conf;
    rep.after_consistency += pc.size();
    if (only && !share_path.empty()) WriteShare(share_path, {pc, kept_conf});
    prog.Tick();
  }
  prog.Done();
  if (only) return {};
  // Extent from all kept points (used for the relative tolerances).
  std::vector<Eigen::Vector3f> all;
  for (const auto& pc : per_frame) all.insert(all.end(), pc.points.begin(), pc.points.end());
  rep.extent = BoundingDiagonal(all);
  if (opt.icp) {
    PointCloud model;
    for (int i = 0; i < n; ++i) {
      PointCloud& pc = per_frame[i];
      if (pc.size() == 0) continue;
      if (model.size() > size_t(std::max(0, opt.icp_min_model_points))) {
        PointCloud src = VoxelDownsample(pc, rep.extent * opt.icp_voxel_rel);
        bool conv = false;
        const Sim3 T = IcpPointToPlane(src, VoxelDownsample(model, rep.extent * opt.icp_voxel_rel), rep.extent * opt.icp_max_distance_rel,
                                       opt.icp_iterations, &conv);
        const double rot = RotationAngleDeg(T.R, Eigen::Matrix3d::Identity());
        if (!conv || T.t.norm() > opt.icp_max_translation_rel * rep.extent || rot > opt.icp_max_rotation_deg) {
          rep.icp_rejected.push_back(pred.frames[i].name + ": ICP moved " + std::to_string(T.t.norm()) + " / " + std::to_string(rot) + " deg (or did not converge); frame kept as predicted");
        } else {
          for (auto& p : pc.points) p = T(p.cast<double>()).cast<float>();
          for (auto& nn : pc.normals) nn = (T.R * nn.cast<double>()).cast<float>();
          // The frame's pose moves with it, so later stages see the corrected registration.
          Pose& P = pred.frames[i].pose;
          P.R = T.R * P.R;
          P.t = (T.R * (s * P.t) + T.t) / s;
          rep.icp_moved.push_back({{"frame", pred.frames[i].name}, {"translation", T.t.norm()}, {"rotation_deg", rot}});
        }
      }
      model.points.insert(model.points.end(), pc.points.begin(), pc.points.end());
      model.normals.insert(model.normals.end(), pc.normals.begin(), pc.normals.end());
    }
  }
  PointCloud cloud;
  if (rep.input_points == 0 && !pred.sparse.Empty()) {
    // Sparse-only prediction: the fused cloud is the core's triangulated points.
    for (const auto& sp : pred.sparse.points) {
      cloud.points.push_back((sp.xyz * s).cast<float>());
      cloud.colors.push_back(sp.rgb);
      cloud.confidence.push_back(float(sp.track.size()));
    }
    rep.after_confidence = rep.after_consistency = cloud.size();
  }
  for (const auto& pc : per_frame) {
    cloud.points.insert(cloud.points.end(), pc.points.begin(), pc.points.end());
    cloud.normals.insert(cloud.normals.end(), pc.normals.begin(), pc.normals.end());
    cloud.colors.insert(cloud.colors.end(), pc.colors.begin(), pc.colors.end());
    cloud.confidence.insert(cloud.confidence.end(), pc.confidence.begin(), pc.confidence.end());
  }
  if (opt.voxel_size_rel > 0) cloud = VoxelDownsample(cloud, opt.voxel_size_rel * rep.extent);
  rep.after_voxel = cloud.size();
  cloud = RemoveStatisticalOutliers(cloud, opt.outlier_neighbours, opt.outlier_std);
  rep.after_outliers = cloud.size();
  if (cloud.size() > size_t(opt.normal_neighbours)) EstimateNormals(cloud, opt.normal_neighbours, nullptr);
  if (report) *report = rep;
  spdlog::info("fuse: {} input points, {} after confidence/edges, {} after consistency, {} after voxel, {} after outliers", rep.input_points,
               rep.after_confidence, rep.after_consistency, rep.after_voxel, rep.after_outliers);
  return cloud;
}

}  // namespace dage
