// BuildColmapModel: a COLMAP sparse model from a Prediction, with multi-view tracks.
#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <unordered_set>

#include "base/error.h"
#include "stages/export/run_export.h"
#include "scene/pointmap_lookup.h"
#include "scene/voxel_cell.h"

namespace dage {
namespace {

bool Valid(const cv::Vec3f& p) { return std::isfinite(p[2]) && p[2] > 0; }

}  // namespace

ColmapModel BuildColmapModel(const std::vector<Frame>& frames, const Prediction& pred, const ExportOptions& opt) {
  ColmapModel m;
  const double s = pred.metric_scale;
  const int n = int(pred.frames.size());
  std::vector<uint32_t> image_id(n, 0);
  std::vector<Intrinsics> full(n);
  std::map<uint32_t, int> camera_of_id;  // COLMAP camera id -> ingest camera id
  // Cameras at the original resolution.
  for (int i = 0; i < n; ++i) {
    const auto& f = pred.frames[i];
    if (!f.registered) continue;
    const int W = f.original_width > 0 ? f.original_width : (i < int(frames.size()) ? frames[i].width : f.intrinsics.width);
    const int H = f.original_height > 0 ? f.original_height : (i < int(frames.size()) ? frames[i].height : f.intrinsics.height);
    full[i] = (f.intrinsics.width == W && f.intrinsics.height == H) ? f.intrinsics : f.intrinsics.Rescaled(W, H);
    ColmapCamera cam;
    // "auto": the model that holds the core's lens exactly (PINHOLE when it has none).
    cam.model = opt.camera_model == "auto" ? ColmapModelNameOf(full[i]) : opt.camera_model;
    cam.width = W;
    cam.height = H;
    cam.params = ColmapParamsOf(cam.model, full[i]);
    // Frames share a COLMAP camera when ingest gave them one camera and the core the same
    // intrinsics (a core may give each frame its own focal).
    const int ingest_camera = i < int(frames.size()) ? frames[i].camera_id : 0;
    uint32_t cid = 0;
    if (!opt.per_frame_cameras)
      for (const auto& [id, c] : m.cameras)
        if (camera_of_id[id] == ingest_camera && c.model == cam.model && c.width == cam.width && c.height == cam.height && c.params == cam.params) cid = id;
    if (cid == 0) {
      cid = uint32_t(m.cameras.size() + 1);
      cam.id = cid;
      m.cameras[cid] = cam;
      camera_of_id[cid] = ingest_camera;
    }
    ColmapImage im;
    im.id = uint32_t(i + 1);
    im.camera_id = cid;
    im.name = f.name;
    const Eigen::Quaterniond q(f.pose.RotationWorldToCamera());
    im.qvec = {q.w(), q.x(), q.y(), q.z()};
    const Eigen::Vector3d t = f.pose.TranslationWorldToCamera() * s;
    im.tvec = {t.x(), t.y(), t.z()};
    image_id[i] = im.id;
    m.images[im.id] = im;
  }
  auto colour_at = [&](int i, double u, double v) -> std::array<uint8_t, 3> {
    if (i >= int(frames.size()) || frames[i].image.empty()) return {128, 128, 128};
    const int x = std::clamp(int(std::lround(u)), 0, frames[i].image.cols - 1), y = std::clamp(int(std::lround(v)), 0, frames[i].image.rows - 1);
    const cv::Vec3b c = frames[i].image.at<cv::Vec3b>(y, x);
    return {c[0], c[1], c[2]};
  };
  uint64_t next_point = 1;
  if (!pred.sparse.Empty()) {
    // Tracks of the core: every keypoint becomes a 2D point, observed ones link to their 3D point.
    for (int i = 0; i < n; ++i) {
      if (!image_id[i] || i >= int(pred.sparse.keypoints.size())) continue;
      auto& im = m.images[image_id[i]];
      for (const auto& kp : pred.sparse.keypoints[i]) im.points2d.push_back({kp.x() + 0.5, kp.y() + 0.5, -1});
    }
    for (const auto& sp : pred.sparse.points) {
      ColmapPoint3D p;
      for (const auto& te : sp.track) {
        if (te.frame < 0 || te.frame >= n || !image_id[te.frame]) continue;
        p.track.push_back({image_id[te.frame], uint32_t(te.keypoint)});
      }
      if (p.track.size() < 2 && !opt.keep_single_view) continue;
      p.id = next_point++;
      const Eigen::Vector3d X = sp.xyz * s;
      p.xyz = {X.x(), X.y(), X.z()};
      p.rgb = sp.rgb;
      for (const auto& t : p.track) m.images[t.image_id].points2d[t.point2d_idx].point3d_id = int64_t(p.id);
      m.points[p.id] = std::move(p);
    }
  } else {
    // Tracks from the pointmaps: sample pixels, project into every other frame, keep an
    // observation where the point is in front, inside and agrees with that frame's depth.
    size_t valid_total = 0;
    for (const auto& f : pred.frames)
      if (f.registered && !f.points.empty()) valid_total += size_t(cv::countNonZero(f.confidence > 0));
    const int stride = std::max(1, int(std::ceil(std::sqrt(double(valid_total) / std::max(1, opt.max_points)))));
    // Optional voxel subsampling: one 3D point per occupied voxel (size relative to the extent).
    double voxel = 0;
    if (opt.voxel_rel > 0) {
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
      for (const auto& f : pred.frames)
        if (f.registered) { lo = lo.cwiseMin(f.pose.t); hi = hi.cwiseMax(f.pose.t); }
      voxel = opt.voxel_rel * std::max(1e-9, (hi - lo).norm());
    }
    std::unordered_set<VoxelCell, VoxelCellHash> used_voxels;
    for (int i = 0; i < n; ++i) {
      const auto& f = pred.frames[i];
      if (!image_id[i] || f.points.empty()) continue;
      const double sx = double(full[i].width) / f.points.cols, sy = double(full[i].height) / f.points.rows;
      for (int y = stride / 2; y < f.points.rows; y += stride)
        for (int x = stride / 2; x < f.points.cols; x += stride) {
          const cv::Vec3f pc = f.points.at<cv::Vec3f>(y, x);
          if (!Valid(pc) || !(f.confidence.at<float>(y, x) > 0)) continue;
          const Eigen::Vector3d Xw = f.pose.CameraToWorld(Eigen::Vector3d(pc[0], pc[1], pc[2]));
          if (voxel > 0) {
            const VoxelCell cell{int64_t(std::floor(Xw.x() / voxel)), int64_t(std::floor(Xw.y() / voxel)), int64_t(std::floor(Xw.z() / voxel))};
            if (!used_voxels.insert(cell).second) continue;
          }
          std::vector<std::pair<int, Eigen::Vector2d>> obs;
          obs.push_back({i, Eigen::Vector2d((x + 0.5) * sx, (y + 0.5) * sy)});
          for (int j = 0; j < n; ++j) {
            const auto& g = pred.frames[j];
            if (j == i || !image_id[j] || g.points.empty()) continue;
            PointmapSample sj;
            if (!SamplePointmap(g, Xw, &sj) || !PointmapAgrees(sj, opt.track_rel_depth, true)) continue;  // occluded or inconsistent
            const Eigen::Vector2d full_uv = full[j].ProjectWithLens(sj.camera_point) + Eigen::Vector2d(0.5, 0.5);
            obs.push_back({j, full_uv});
          }
          if (obs.size() < 2 && !opt.keep_single_view) continue;
          ColmapPoint3D p;
          p.id = next_point++;
          const Eigen::Vector3d X = Xw * s;
          p.xyz = {X.x(), X.y(), X.z()};
          p.rgb = colour_at(i, (x + 0.5) * sx - 0.5, (y + 0.5) * sy - 0.5);
          for (const auto& [j, uv] : obs) {
            auto& im = m.images[image_id[j]];
            p.track.push_back({im.id, uint32_t(im.points2d.size())});
            im.points2d.push_back({uv.x(), uv.y(), int64_t(p.id)});
          }
          m.points[p.id] = std::move(p);
        }
    }
  }
  // Reprojection error of every point against its observations.
  for (auto& [id, p] : m.points) {
    double e = 0;
    for (const auto& t : p.track) {
      const auto& im = m.images[t.image_id];
      const auto& cam = m.cameras[im.camera_id];
      const Eigen::Quaterniond q(im.qvec[0], im.qvec[1], im.qvec[2], im.qvec[3]);
      const Eigen::Vector3d xc = q * Eigen::Vector3d(p.xyz[0], p.xyz[1], p.xyz[2]) + Eigen::Vector3d(im.tvec[0], im.tvec[1], im.tvec[2]);
      const Eigen::Vector2d px = IntrinsicsOfColmapCamera(cam).ProjectWithLens(xc) + Eigen::Vector2d(0.5, 0.5);
      const auto& o = im.points2d[t.point2d_idx];
      e += std::hypot(px.x() - o.x, px.y() - o.y);
    }
    p.error = p.track.empty() ? 0 : e / p.track.size();
  }
  return m;
}

}  // namespace dage
