#include "stages/export/dense_workspace.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "base/atomic_file.h"
#include "base/error.h"
#include "scene/undistortion.h"

namespace dage {
namespace fs = std::filesystem;

void WriteColmapArray(const std::string& path, const cv::Mat& m) {
  const int C = m.channels();
  std::string out = std::to_string(m.cols) + "&" + std::to_string(m.rows) + "&" + std::to_string(C) + "&";
  std::vector<cv::Mat> ch;
  cv::split(m, ch);
  for (int c = 0; c < C; ++c) {
    cv::Mat f;
    ch[c].convertTo(f, CV_32F);
    for (int y = 0; y < f.rows; ++y) out.append(reinterpret_cast<const char*>(f.ptr<float>(y)), sizeof(float) * f.cols);
  }
  WriteFileAtomically(path, out);
}

cv::Mat ReadColmapArray(const std::string& path) {
  const std::string b = ReadFile(path);
  int w = 0, h = 0, c = 0;
  size_t pos = 0;
  for (int* v : {&w, &h, &c}) {
    const size_t amp = b.find('&', pos);
    if (amp == std::string::npos || amp - pos > 12) Fail(path, "bad COLMAP array header", "re-export the dense workspace");
    *v = std::atoi(b.substr(pos, amp - pos).c_str());
    pos = amp + 1;
  }
  if (w <= 0 || h <= 0 || c <= 0 || c > 4 || b.size() - pos != size_t(w) * h * c * 4) Fail(path, "COLMAP array size does not match its header", "re-export the dense workspace");
  std::vector<cv::Mat> ch;
  for (int k = 0; k < c; ++k) {
    cv::Mat m(h, w, CV_32F);
    std::memcpy(m.data, b.data() + pos + size_t(k) * w * h * 4, size_t(w) * h * 4);
    ch.push_back(m);
  }
  cv::Mat out;
  cv::merge(ch, out);
  return out;
}

void WriteDenseWorkspace(const std::string& dir, const std::vector<Frame>& frames, const Prediction& pred, const ColmapModel& model) {
  fs::create_directories(dir + "/images");
  fs::create_directories(dir + "/stereo/depth_maps");
  fs::create_directories(dir + "/stereo/normal_maps");
  // COLMAP's MVS reads undistorted PINHOLE cameras: write the sparse model as PINHOLE.
  // Images seen through a lens are undistorted onto the same focal and principal point (as
  // COLMAP's image_undistorter, without its cropping), and so are their keypoints and maps.
  ColmapModel sparse = model;
  for (auto& [id, im] : sparse.images) {
    const Intrinsics lens = IntrinsicsOfColmapCamera(model.cameras.at(im.camera_id));
    if (!lens.HasDistortion()) continue;
    const Intrinsics pin = lens.Pinhole();
    for (auto& p : im.points2d) {
      const Eigen::Vector2d u = pin.Project(lens.UnprojectWithLens(p.x - 0.5, p.y - 0.5));
      if (u.allFinite()) { p.x = u.x() + 0.5; p.y = u.y() + 0.5; }
    }
  }
  for (auto& [id, c] : sparse.cameras) {
    const auto [fx, fy, cx, cy] = ColmapPinholeOf(c);
    c.model = "PINHOLE";
    c.params = {fx, fy, cx, cy};
  }
  WriteColmapBinary(sparse, dir + "/sparse");
  std::ostringstream fusion_cfg, pm_cfg;
  for (size_t i = 0; i < pred.frames.size(); ++i) {
    const auto& f = pred.frames[i];
    if (!f.registered || f.points.empty() || i >= frames.size()) continue;
    const int W = frames[i].width, H = frames[i].height;
    const Intrinsics lens = f.intrinsics.At(W, H);
    cv::Mat bgr;
    cv::cvtColor(lens.HasDistortion() ? UndistortImage(frames[i].image, lens, cv::INTER_LINEAR) : frames[i].image, bgr, cv::COLOR_RGB2BGR);
    WriteAtomically(dir + "/images/" + f.name, [&](const std::string& tmp) {
      if (!cv::imwrite(tmp, bgr)) Fail(tmp, "cannot write image", "check disk space");
    });
    // Depth (metric-scaled z) and camera-facing normals, resampled to the original size.
    cv::Mat depth(f.points.size(), CV_32F, cv::Scalar(0)), normal(f.points.size(), CV_32FC3, cv::Scalar(0, 0, 0));
    for (int y = 0; y < f.points.rows; ++y)
      for (int x = 0; x < f.points.cols; ++x) {
        const cv::Vec3f p = f.points.at<cv::Vec3f>(y, x);
        if (!(f.confidence.at<float>(y, x) > 0) || !std::isfinite(p[2]) || p[2] <= 0) continue;
        depth.at<float>(y, x) = float(p[2] * pred.metric_scale);
        const cv::Vec3f a = f.points.at<cv::Vec3f>(y, std::min(f.points.cols - 1, x + 1)), b = f.points.at<cv::Vec3f>(y, std::max(0, x - 1));
        const cv::Vec3f c = f.points.at<cv::Vec3f>(std::min(f.points.rows - 1, y + 1), x), d = f.points.at<cv::Vec3f>(std::max(0, y - 1), x);
        cv::Vec3f n = (a - b).cross(c - d);
        const float l = float(cv::norm(n));
        if (!(l > 0) || !std::isfinite(l)) n = cv::Vec3f(0, 0, -1);
        else n /= l;
        if (n.dot(p) > 0) n = -n;
        normal.at<cv::Vec3f>(y, x) = n;
      }
    if (depth.cols != W || depth.rows != H) {
      cv::resize(depth, depth, cv::Size(W, H), 0, 0, cv::INTER_NEAREST);
      cv::resize(normal, normal, cv::Size(W, H), 0, 0, cv::INTER_NEAREST);
    }
    if (lens.HasDistortion()) {
      depth = UndistortImage(depth, lens, cv::INTER_NEAREST);
      normal = UndistortImage(normal, lens, cv::INTER_NEAREST);
    }
    WriteColmapArray(dir + "/stereo/depth_maps/" + f.name + ".geometric.bin", depth);
    WriteColmapArray(dir + "/stereo/normal_maps/" + f.name + ".geometric.bin", normal);
    fusion_cfg << f.name << "\n";
    pm_cfg << f.name << "\n__auto__, 20\n";
  }
  WriteFileAtomically(dir + "/stereo/fusion.cfg", fusion_cfg.str());
  WriteFileAtomically(dir + "/stereo/patch-match.cfg", pm_cfg.str());
}

}  // namespace dage
