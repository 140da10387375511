#include "stages/eval/eval.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "fusion/cloud_ops.h"
#include "base/atomic_file.h"
#include "base/error.h"
#include "export/ply_io.h"
#include "stages/eval/chunk_graph_view.h"
#include "stages/eval/metrics.h"
#include "stages/eval/report.h"
#include "stages/eval/scan_eval.h"
#include "stages/eval/scan_io.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

// Predicted depth (z times the metric scale) resampled by nearest neighbour to w x h.
cv::Mat PredDepthAt(const FramePrediction& f, double scale, int w, int h) {
  cv::Mat d(h, w, CV_32F, cv::Scalar(0));
  if (f.points.empty()) return d;
  for (int y = 0; y < h; ++y) {
    const int py = std::min(f.points.rows - 1, int((y + 0.5) * f.points.rows / h));
    for (int x = 0; x < w; ++x) {
      const int px = std::min(f.points.cols - 1, int((x + 0.5) * f.points.cols / w));
      const cv::Vec3f p = f.points.at<cv::Vec3f>(py, px);
      if (f.confidence.at<float>(py, px) > 0 && std::isfinite(p[2]) && p[2] > 0) d.at<float>(y, x) = float(p[2] * scale);
    }
  }
  return d;
}

cv::Mat PredPointsAt(const FramePrediction& f, double scale, int w, int h) {
  cv::Mat out(h, w, CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  if (f.points.empty()) return out;
  for (int y = 0; y < h; ++y) {
    const int py = std::min(f.points.rows - 1, int((y + 0.5) * f.points.rows / h));
    for (int x = 0; x < w; ++x) {
      const int px = std::min(f.points.cols - 1, int((x + 0.5) * f.points.cols / w));
      if (f.confidence.at<float>(py, px) > 0) out.at<cv::Vec3f>(y, x) = f.points.at<cv::Vec3f>(py, px) * float(scale);
    }
  }
  return out;
}

cv::Mat GtPoints(const cv::Mat& depth, const Intrinsics& in) {
  cv::Mat out(depth.size(), CV_32FC3, cv::Scalar(0, 0, 0));
  const Intrinsics k = in.width == depth.cols ? in : in.Rescaled(depth.cols, depth.rows);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) {
      const float z = depth.at<float>(y, x);
      if (!(z > 0)) continue;
      const Eigen::Vector3d ray = k.UnprojectWithLens(x, y);  // the pixel's ray through the lens (the pinhole ray without one)
      out.at<cv::Vec3f>(y, x) = cv::Vec3f(float(ray.x() * z), float(ray.y() * z), z);
    }
  return out;
}

PointCloud SurfaceFromGtDepth(const GroundTruth& gt, double voxel) {
  PointCloud c;
  for (size_t i = 0; i < gt.size(); ++i) {
    const cv::Mat P = GtPoints(gt.depth[i], gt.intrinsics[i]);
    for (int y = 0; y < P.rows; y += 2)
      for (int x = 0; x < P.cols; x += 2) {
        const cv::Vec3f p = P.at<cv::Vec3f>(y, x);
        if (p[2] > 0) c.points.push_back(gt.poses[i].CameraToWorld(Eigen::Vector3d(p[0], p[1], p[2])).cast<float>());
      }
  }
  c = VoxelDownsample(c, voxel);
  EstimateNormals(c, 20, nullptr);
  return c;
}

PointCloud Subsample(const PointCloud& c, size_t max_points) {
  if (c.size() <= max_points) return c;
  PointCloud o;
  const double step = double(c.size()) / max_points;
  for (double k = 0; size_t(k) < c.size(); k += step) {
    const size_t i = size_t(k);
    o.points.push_back(c.points[i]);
    if (c.HasNormals()) o.normals.push_back(c.normals[i]);
    if (c.HasColors()) o.colors.push_back(c.colors[i]);
  }
  return o;
}

// Where the alignment to the scan starts: a given transform, else the Umeyama alignment of the
// camera centres to ground-truth cameras in the scan's frame (cameras, when there are any), else
// nothing. *method names it for the summary.
Sim3 ScanStart(const EvalOptions& opt, const Sim3* cameras, std::string* method) {
  if (!opt.gt_transform.empty()) {
    *method = "given transform (" + opt.gt_transform + ")";
    return ReadTransformFile(opt.gt_transform);
  }
  if (cameras) {
    *method = std::string("camera centres (Umeyama ") + (opt.metric ? "SE(3)" : "Sim(3)") + " to the ground-truth cameras, in the scan's frame)";
    return *cameras;
  }
  *method = "none (the reconstruction is taken to be in the scan's frame)";
  return Sim3();
}

void AddScanToReport(const ScanEvalResult& se, ReportData& rd) {
  for (const auto& t : se.tnt) rd.pr_curves.push_back({t.tau, t.curve_distance, t.curve_precision, t.curve_recall});
  rd.recon_to_scan = se.recon_distance;
  rd.scan_to_recon = se.scan_distance;
  rd.view_cloud = se.recon_coloured;
  rd.view_colour_max = se.colour_max;
  rd.view_caption = "Reconstruction coloured by distance to the scan (down-sampled at tau / 2)";
}

}  // namespace

nlohmann::json EvaluateCloudFile(const std::string& cloud_path, const EvalOptions& opt, const std::string& out_dir) {
  if (opt.gt_scan.empty()) Fail("--gt-scan", "dage eval --cloud needs a scan to compare with", "pass --gt-scan SCAN.ply");
  const PointCloud cloud = LoadScanPoints(cloud_path, opt.scan_mesh_samples);
  std::string method;
  const Sim3 init = ScanStart(opt, nullptr, &method);
  ScanEvalResult se = EvaluateAgainstScan(cloud, init, method, opt, out_dir);
  nlohmann::json summary;
  summary["gt"] = nullptr;
  summary["cloud_file"] = cloud_path;
  summary["scan"] = se.summary;
  ReportData rd;
  rd.units = se.units;
  rd.view_points = size_t(std::max(1000, opt.viewer_points));
  AddScanToReport(se, rd);
  rd.summary = summary;
  WriteFileAtomically(out_dir + "/report.html", RenderHtmlReport(rd));
  WriteFileAtomically(out_dir + "/summary.json", summary.dump(1));
  return summary;
}

nlohmann::json EvaluateAll(const std::vector<cv::Mat>& images, const Prediction& pred, const PointCloud* fused, const GroundTruth& gt,
                           const EvalOptions& opt, const std::string& out_dir, const nlohmann::json* chunk_graph) {
  const int n = int(pred.frames.size());
  auto last = std::chrono::steady_clock::now();
  auto lap = [&last](const char* what) {
    const auto now = std::chrono::steady_clock::now();
    spdlog::debug("eval: {} {:.2f} s", what, std::chrono::duration<double>(now - last).count());
    last = now;
  };
  std::vector<int> match(n, -1);
  int named = 0;
  const bool have_gt = gt.size() > 0;  // false: only a scan to compare with
  for (int i = 0; i < n && have_gt; ++i) {
    match[i] = gt.Find(pred.frames[i].name);
    named += match[i] >= 0;
  }
  if (have_gt && named < n) {
    if (int(gt.size()) < n)
      Fail(gt.source, "has " + std::to_string(gt.size()) + " frames, fewer than the workspace's " + std::to_string(n) + " (and names do not match)",
           "give the ground truth of the same frames, or select with ?every=N&frames=a-b");
    if (named == 0 && int(gt.size()) == n) {
      for (int i = 0; i < n; ++i) match[i] = i;
      spdlog::warn("eval: frame names differ from the ground truth; matching by order");
    } else if (named == 0) {
      Fail(gt.source, "shares no frame names with the workspace", "give the ground truth of these frames");
    }
  }
  nlohmann::json summary;
  summary["gt"] = have_gt ? nlohmann::json(gt.source) : nlohmann::json(nullptr);
  summary["protocol"] = {{"pose_alignment", opt.metric ? "SE3 (Umeyama on camera centres)" : "Sim3 (Umeyama on camera centres)"},
                         {"rpe", "evo: E=(G_i^-1 G_j)^-1 (P_i^-1 P_j), RMSE"},
                         {"depth", "one median scale for the sequence, pixels valid in both"},
                         {"pointmaps", "MoGe Rel^p / delta^p, per-frame scale"},
                         {"cloud", "Umeyama Sim3 on corresponding pixels (or centres), point-to-point ICP, nearest neighbours"},
                         {"icp_threshold", opt.icp_threshold}, {"delta_threshold", opt.delta_threshold}, {"pointmap_delta", opt.pointmap_delta}};
  // Extent: the ground-truth surface when present, else the camera centres.
  std::vector<Eigen::Vector3f> gcs;
  for (const auto& p : gt.poses) gcs.push_back(p.t.cast<float>());
  double extent = gt.surface.size() ? BoundingDiagonal(gt.surface.points) : BoundingDiagonal(gcs);
  if (extent <= 0) extent = 1;
  if (have_gt) summary["extent"] = extent;

  ReportData rd;
  rd.units = opt.units.empty() ? "scene units" : opt.units;
  rd.view_points = size_t(std::max(1000, opt.viewer_points));
  std::vector<Pose> est, ref;
  std::vector<int> reg_idx;
  for (int i = 0; i < n; ++i) {
    if (!pred.frames[i].registered || match[i] < 0) continue;
    Pose p = pred.frames[i].pose;
    p.t *= pred.metric_scale;
    est.push_back(p);
    ref.push_back(gt.poses[match[i]]);
    reg_idx.push_back(i);
  }
  TrajectoryMetrics tm;
  if (est.size() >= 3) {
    tm = EvaluateTrajectory(est, ref, !opt.metric);
    summary["poses"] = {{"registered", pred.NumRegistered()}, {"total", n}, {"ate_rmse", tm.ate_rmse}, {"ate_mean", tm.ate_mean},
                        {"ate_median", tm.ate_median}, {"ate_rmse_rel_extent", tm.ate_rmse / extent},
                        {"rotation_error_mean_deg", tm.rotation_error_mean_deg}, {"rotation_error_median_deg", tm.rotation_error_median_deg},
                        {"rpe_trans_consecutive", tm.rpe_trans_consecutive}, {"rpe_rot_consecutive_deg", tm.rpe_rot_consecutive_deg},
                        {"rpe_trans_all", tm.rpe_trans_all}, {"rpe_rot_all_deg", tm.rpe_rot_all_deg}, {"alignment_scale", tm.alignment.s}};
    for (size_t k = 0; k < est.size(); ++k) {
      rd.gt_centres.push_back(ref[k].t);
      rd.est_centres.push_back(tm.alignment(est[k].t));
      rd.frame_names.push_back(pred.frames[reg_idx[k]].name);
    }
    rd.position_errors = tm.position_errors;
    rd.rotation_errors = tm.rotation_errors_deg;
  } else if (have_gt) {
    summary["poses"] = {{"registered", pred.NumRegistered()}, {"total", n}, {"note", "fewer than 3 registered frames: no alignment"}};
  }

  if (chunk_graph && chunk_graph->is_object()) {
    rd.chunk_graph = *chunk_graph;
    const ChunkGraphView v = MakeChunkGraphView(*chunk_graph, reg_idx);
    summary["chunks"] = {{"chunks", v.chunks}, {"loops_accepted", v.loops_accepted}, {"loops_rejected", v.loops_rejected}};
    // Aligned centres where the ground truth has poses, else the estimate as it is.
    if (!rd.est_centres.empty()) {
      rd.chunk_centres = rd.est_centres;
      rd.chunk_centre_frames = reg_idx;
    } else {
      for (int i = 0; i < n; ++i)
        if (pred.frames[i].registered) rd.chunk_centres.push_back(pred.frames[i].pose.t), rd.chunk_centre_frames.push_back(i);
    }
  }
  lap("poses");
  // Depth and pointmaps.
  std::vector<cv::Mat> pd, gd, pp, gp;
  std::vector<int> depth_frames;
  if (gt.HasDepth()) {
    for (int i : reg_idx) {
      const cv::Mat& g = gt.depth[match[i]];
      pd.push_back(PredDepthAt(pred.frames[i], pred.metric_scale, g.cols, g.rows));
      gd.push_back(g);
      pp.push_back(PredPointsAt(pred.frames[i], pred.metric_scale, g.cols, g.rows));
      gp.push_back(GtPoints(g, gt.intrinsics[match[i]]));
      depth_frames.push_back(i);
    }
    const DepthMetrics dm = EvaluateDepth(pd, gd, false, opt.delta_threshold);
    const DepthMetrics dms = EvaluateDepth(pd, gd, true, opt.delta_threshold);
    summary["depth"] = {{"abs_rel", dm.abs_rel}, {"delta", dm.delta}, {"coverage", dm.coverage}, {"scale", dm.scale}, {"pixels", dm.pixels},
                        {"abs_rel_scale_shift", dms.abs_rel}, {"delta_scale_shift", dms.delta}};
    const PointmapMetrics pm = EvaluatePointmaps(pp, gp, false, opt.pointmap_delta);
    const PointmapMetrics pms = EvaluatePointmaps(pp, gp, true, opt.pointmap_delta);
    summary["pointmaps"] = {{"rel", pm.rel}, {"delta", pm.delta}, {"rel_scale_shift", pms.rel}, {"delta_scale_shift", pms.delta}, {"pixels", pm.pixels}};
  }

  lap("depth and pointmaps");
  // Clouds.
  if (fused && fused->size() > 0) {
    PointCloud ref_cloud = gt.surface;
    if (ref_cloud.size() == 0 && gt.HasDepth()) ref_cloud = SurfaceFromGtDepth(gt, extent * 0.002);
    if (ref_cloud.size() > 0) {
      Sim3 T = tm.alignment;
      if (gt.HasDepth() && !pp.empty()) {
        // Corresponding pixels: predicted world points against GT world points.
        std::vector<Eigen::Vector3d> a, b;
        for (size_t k = 0; k < pp.size(); ++k) {
          const int i = depth_frames[k];
          const FramePrediction& f = pred.frames[i];
          Pose P = f.pose;
          P.t *= pred.metric_scale;
          for (int y = 0; y < pp[k].rows; y += 8)
            for (int x = 0; x < pp[k].cols; x += 8) {
              const cv::Vec3f q = pp[k].at<cv::Vec3f>(y, x), g = gp[k].at<cv::Vec3f>(y, x);
              if (!std::isfinite(q[0]) || !(g[2] > 0)) continue;
              a.push_back(P.CameraToWorld(Eigen::Vector3d(q[0], q[1], q[2])));
              b.push_back(gt.poses[match[i]].CameraToWorld(Eigen::Vector3d(g[0], g[1], g[2])));
            }
        }
        if (a.size() >= 10) T = Umeyama(a, b, !opt.metric);
      }
      PointCloud aligned = Subsample(*fused, opt.max_eval_points);
      for (auto& p : aligned.points) p = T(p.cast<double>()).cast<float>();
      for (auto& nrm : aligned.normals) nrm = (T.R * nrm.cast<double>()).cast<float>();
      const PointCloud ref_sub = Subsample(ref_cloud, opt.max_eval_points);
      std::vector<Eigen::Vector3d> src, dst;
      for (size_t i = 0; i < aligned.size(); i += std::max<size_t>(1, aligned.size() / 20000)) src.push_back(aligned.points[i].cast<double>());
      for (const auto& p : ref_sub.points) dst.push_back(p.cast<double>());
      const Sim3 icp = IcpPointToPoint(src, dst, opt.icp_threshold, 30, false);
      for (auto& p : aligned.points) p = icp(p.cast<double>()).cast<float>();
      for (auto& nrm : aligned.normals) nrm = (icp.R * nrm.cast<double>()).cast<float>();
      const double thr = opt.fscore_threshold > 0 ? opt.fscore_threshold : 0.005 * extent;
      const CloudMetrics cm = EvaluateClouds(aligned, ref_sub, thr);
      summary["cloud"] = {{"accuracy_mean", cm.accuracy_mean}, {"accuracy_median", cm.accuracy_median}, {"completeness_mean", cm.completeness_mean},
                          {"completeness_median", cm.completeness_median}, {"chamfer", cm.chamfer}, {"normal_consistency", cm.normal_consistency},
                          {"precision", cm.precision}, {"recall", cm.recall}, {"fscore", cm.fscore}, {"fscore_threshold", thr},
                          {"accuracy_rel_extent", cm.accuracy_mean / extent}, {"completeness_rel_extent", cm.completeness_mean / extent},
                          {"pred_points", aligned.size()}, {"gt_points", ref_sub.size()}, {"reference", gt.surface.size() ? "dataset surface" : "fused GT depth"}};
      rd.accuracy_distances = cm.accuracy_distances;
      rd.accuracy_threshold = thr;
      PointCloud err = aligned;
      ColourByDistance(err, cm.accuracy_distances, 4 * thr);
      WritePly(out_dir + "/error_cloud.ply", err);
      rd.view_cloud = err;
      rd.view_colour_max = 4 * thr;
      rd.view_caption = "Fused cloud coloured by distance to the ground-truth surface";
    }
  }
  lap("clouds");
  if (!opt.gt_scan.empty() && fused && fused->size() > 0) {
    std::string method;
    const Sim3 init = ScanStart(opt, est.size() >= 3 ? &tm.alignment : nullptr, &method);
    if (opt.gt_transform.empty() && est.size() < 3)
      spdlog::warn("eval: no --gt cameras and no --gt-transform: the fused cloud is taken to be near the scan's frame for ICP");
    ScanEvalResult se = EvaluateAgainstScan(*fused, init, method, opt, out_dir);
    summary["scan"] = se.summary;
    AddScanToReport(se, rd);
    lap("scan");
  }
  if (rd.view_cloud.points.empty() && fused && fused->size() > 0) {
    rd.view_cloud = *fused;
    rd.view_caption = "Fused cloud (its own colours)";
  }
  fs::create_directories(out_dir);
  std::ostringstream csv;
  csv << "name,registered,position_error,rotation_error_deg,abs_rel,delta,coverage\n";
  for (int i = 0; i < n; ++i) {
    csv << pred.frames[i].name << "," << (pred.frames[i].registered ? 1 : 0);
    auto it = std::find(reg_idx.begin(), reg_idx.end(), i);
    if (it != reg_idx.end() && !tm.position_errors.empty()) {
      const size_t k = it - reg_idx.begin();
      csv << "," << tm.position_errors[k] << "," << tm.rotation_errors_deg[k];
    } else {
      csv << ",,";
    }
    auto dt = std::find(depth_frames.begin(), depth_frames.end(), i);
    if (dt != depth_frames.end()) {
      const size_t k = dt - depth_frames.begin();
      const DepthMetrics f = EvaluateDepth({pd[k]}, {gd[k]}, false, opt.delta_threshold);
      csv << "," << f.abs_rel << "," << f.delta << "," << f.coverage;
    } else {
      csv << ",,,";
    }
    csv << "\n";
  }
  WriteFileAtomically(out_dir + "/per_frame.csv", csv.str());
  // Report: a few frames spread over the sequence.
  for (int r = 0; r < std::min<int>(opt.report_frames, depth_frames.size()); ++r) {
    const size_t k = depth_frames.size() * r / std::max(1, opt.report_frames);
    const int i = depth_frames[k];
    ReportFrame rf;
    rf.name = pred.frames[i].name;
    rf.gt_depth = gd[k];
    cv::Mat pdk = pd[k].clone();
    if (summary["depth"].contains("scale")) pdk *= summary["depth"]["scale"].get<double>();
    rf.pred_depth = pdk;
    rf.image = i < int(images.size()) && !images[i].empty() ? images[i] : cv::Mat(gd[k].size(), CV_8UC3, cv::Scalar(0, 0, 0));
    if (rf.image.size() != rf.gt_depth.size()) cv::resize(rf.image, rf.image, rf.gt_depth.size());
    rd.frames.push_back(rf);
  }
  lap("per-frame table");
  rd.summary = summary;
  WriteFileAtomically(out_dir + "/report.html", RenderHtmlReport(rd));
  WriteFileAtomically(out_dir + "/summary.json", summary.dump(1));
  return summary;
}

}  // namespace dage
