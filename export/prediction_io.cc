#include "export/prediction_io.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "base/path_exists.h"
#include "base/atomic_file.h"
#include "base/error.h"
#include "scene/json_utils.h"
#include "export/npy_io.h"

namespace dage {
namespace fs = std::filesystem;

static std::string FrameStem(size_t i) {
  char b[32];
  std::snprintf(b, sizeof b, "%05zu", i);
  return b;
}

void WritePrediction(const std::string& dir, const Prediction& p, bool reference_maps) {
  fs::create_directories(dir);
  nlohmann::json j;
  j["core"] = p.core;
  j["metric_scale"] = p.metric_scale;
  j["scale_is_metric"] = p.scale_is_metric;
  j["frames"] = nlohmann::json::array();
  for (size_t i = 0; i < p.frames.size(); ++i) {
    const auto& f = p.frames[i];
    nlohmann::json fj = {{"name", f.name}, {"registered", f.registered},
                         {"original_width", f.original_width}, {"original_height", f.original_height}};
    if (f.registered) {
      fj["intrinsics"] = ToJson(f.intrinsics);
      fj["pose_c2w"] = ToJson(f.pose);
      const std::string stem = FrameStem(i);
      if (reference_maps && (!f.points.empty() || !f.points_path.empty())) {
        if (f.points_path.empty() || f.confidence_path.empty())
          Fail(dir, "frame '" + f.name + "' has maps that were not read from a prediction folder", "write the prediction in full");
        fj["points"] = fs::relative(f.points_path, dir).string();
        fj["confidence"] = fs::relative(f.confidence_path, dir).string();
      } else if (!f.points.empty()) {
        WriteMatNpy(dir + "/" + stem + ".points.npy", f.points);
        WriteMatNpy(dir + "/" + stem + ".conf.npy", f.confidence);
        fj["points"] = stem + ".points.npy";
        fj["confidence"] = stem + ".conf.npy";
      }
    }
    j["frames"].push_back(fj);
  }
  if (!p.sparse.Empty()) {
    const std::string sd = dir + "/sparse";
    fs::create_directories(sd);
    cv::Mat pts(int(p.sparse.points.size()), 7, CV_64F);
    size_t nobs = 0;
    for (const auto& sp : p.sparse.points) nobs += sp.track.size();
    cv::Mat tracks(int(nobs), 3, CV_32S);
    int row = 0;
    for (int k = 0; k < int(p.sparse.points.size()); ++k) {
      const auto& sp = p.sparse.points[k];
      double* r = pts.ptr<double>(k);
      r[0] = sp.xyz.x(); r[1] = sp.xyz.y(); r[2] = sp.xyz.z();
      r[3] = sp.rgb[0]; r[4] = sp.rgb[1]; r[5] = sp.rgb[2]; r[6] = sp.error;
      for (const auto& te : sp.track) {
        int* t = tracks.ptr<int>(row++);
        t[0] = k; t[1] = te.frame; t[2] = te.keypoint;
      }
    }
    WriteMatNpy(sd + "/points.npy", pts);
    WriteMatNpy(sd + "/tracks.npy", tracks);
    for (size_t f = 0; f < p.sparse.keypoints.size(); ++f) {
      const auto& kp = p.sparse.keypoints[f];
      cv::Mat m(int(kp.size()), 2, CV_64F);
      for (int k = 0; k < int(kp.size()); ++k) { m.at<double>(k, 0) = kp[k].x(); m.at<double>(k, 1) = kp[k].y(); }
      WriteMatNpy(sd + "/keypoints_" + FrameStem(f) + ".npy", m);
    }
    j["sparse"] = {{"points", p.sparse.points.size()}, {"observations", nobs}, {"frames", p.sparse.keypoints.size()}};
  }
  WriteFileAtomically(dir + "/prediction.json", j.dump(1));
}

static bool PoseFinite(const Pose& p) { return p.R.allFinite() && p.t.allFinite(); }

Prediction ReadPrediction(const std::string& dir) {
  const std::string jpath = dir + "/prediction.json";
  if (!PathExists(jpath)) Fail(jpath, "missing", "run the core stage first (dage reconstruct ... --until core)");
  nlohmann::json j = ReadJsonFile(jpath);
  Prediction p;
  try {
    p.core = j.at("core");
    p.metric_scale = j.at("metric_scale");
    p.scale_is_metric = j.at("scale_is_metric");
    for (const auto& fj : j.at("frames")) {
      FramePrediction f;
      f.name = fj.at("name");
      f.registered = fj.at("registered");
      f.original_width = fj.value("original_width", 0);
      f.original_height = fj.value("original_height", 0);
      if (f.registered) {
        f.intrinsics = IntrinsicsFromJson(fj.at("intrinsics"));
        f.pose = PoseFromJson(fj.at("pose_c2w"));
        if (fj.contains("points")) {
          // Paths are relative to this folder; a prediction that only changed poses names the
          // maps of the one it came from ("../core/00000.points.npy").
          f.points_path = fs::weakly_canonical(fs::path(dir) / fj.at("points").get<std::string>()).string();
          f.confidence_path = fs::weakly_canonical(fs::path(dir) / fj.at("confidence").get<std::string>()).string();
          f.points = ReadMatNpy(f.points_path);
          f.confidence = ReadMatNpy(f.confidence_path);
        }
      }
      p.frames.push_back(std::move(f));
    }
  } catch (const nlohmann::json::exception& e) {
    Fail(jpath, std::string("malformed prediction (") + e.what() + ")", "re-run the core stage");
  }
  if (!std::isfinite(p.metric_scale) || p.metric_scale <= 0) Fail(jpath, "metric_scale is not a positive finite number", "re-run the core stage");
  for (size_t i = 0; i < p.frames.size(); ++i) {
    auto& f = p.frames[i];
    if (!f.registered) continue;
    if (!PoseFinite(f.pose)) Fail(jpath, "pose of frame '" + f.name + "' has NaN/inf", "re-run the core stage");
    if (f.points.empty()) continue;
    const std::string fp = f.points_path;
    if (f.points.type() != CV_32FC3 || f.confidence.type() != CV_32F || f.points.size() != f.confidence.size())
      Fail(fp, "point/confidence maps have the wrong type or size", "re-run the core stage");
    if (f.points.cols != f.intrinsics.width || f.points.rows != f.intrinsics.height)
      Fail(fp, "map size does not match the intrinsics", "re-run the core stage");
    for (int r = 0; r < f.points.rows; ++r) {
      const cv::Vec3f* pr = f.points.ptr<cv::Vec3f>(r);
      const float* cr = f.confidence.ptr<float>(r);
      for (int c = 0; c < f.points.cols; ++c) {
        if (!std::isfinite(cr[c])) Fail(fp, "confidence has NaN/inf", "re-run the core stage");
        for (int k = 0; k < 3; ++k) {
          if (std::isinf(pr[c][k]) || (std::isnan(pr[c][k]) && cr[c] > 0))
            Fail(fp, "pointmap has NaN/inf at a confident pixel (" + std::to_string(c) + "," + std::to_string(r) + ")", "re-run the core stage");
        }
      }
    }
  }
  const std::string sd = dir + "/sparse";
  if (j.contains("sparse") && PathExists(sd + "/points.npy")) {
    cv::Mat pts = ReadMatNpy(sd + "/points.npy");
    cv::Mat tracks = ReadMatNpy(sd + "/tracks.npy");
    if (pts.cols != 7 || pts.type() != CV_64F || tracks.cols != 3 || tracks.type() != CV_32S)
      Fail(sd, "sparse model arrays have the wrong shape", "re-run the core stage");
    p.sparse.keypoints.resize(p.frames.size());
    for (size_t f = 0; f < p.frames.size(); ++f) {
      const std::string kp = sd + "/keypoints_" + FrameStem(f) + ".npy";
      if (!PathExists(kp)) continue;
      cv::Mat m = ReadMatNpy(kp);
      if (m.rows > 0 && (m.cols != 2 || m.type() != CV_64F)) Fail(kp, "keypoints must be N x 2 float64", "re-run the core stage");
      for (int k = 0; k < m.rows; ++k) p.sparse.keypoints[f].emplace_back(m.at<double>(k, 0), m.at<double>(k, 1));
    }
    p.sparse.points.resize(pts.rows);
    for (int k = 0; k < pts.rows; ++k) {
      const double* r = pts.ptr<double>(k);
      auto& sp = p.sparse.points[k];
      sp.xyz = {r[0], r[1], r[2]};
      sp.rgb = {uint8_t(r[3]), uint8_t(r[4]), uint8_t(r[5])};
      sp.error = r[6];
      if (!sp.xyz.allFinite()) Fail(sd + "/points.npy", "point " + std::to_string(k) + " has NaN/inf", "re-run the core stage");
    }
    for (int t = 0; t < tracks.rows; ++t) {
      const int* r = tracks.ptr<int>(t);
      if (r[0] < 0 || r[0] >= pts.rows || r[1] < 0 || r[1] >= int(p.frames.size()) || r[2] < 0 ||
          r[2] >= int(p.sparse.keypoints[r[1]].size()))
        Fail(sd + "/tracks.npy", "track row " + std::to_string(t) + " names a missing point, frame or keypoint", "re-run the core stage");
      p.sparse.points[r[0]].track.push_back({r[1], r[2]});
    }
  }
  return p;
}

}  // namespace dage
