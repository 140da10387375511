#include "datasets/loaders.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "datasets/synthetic_scene.h"
#include "base/path_exists.h"
#include "base/atomic_file.h"
#include "base/error.h"
#include "export/image_io.h"
#include "scene/json_utils.h"
#include "export/npy_io.h"
#include "export/npz_io.h"
#include "export/ply_io.h"

namespace dage {
namespace fs = std::filesystem;

namespace {

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream f(path);
  if (!f) Fail(path, "cannot open", "check the ground-truth path");
  std::vector<std::string> lines;
  std::string l;
  while (std::getline(f, l)) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    lines.push_back(l);
  }
  return lines;
}

Intrinsics IntrinsicsFromImage(const std::string& path, const Eigen::Matrix3d& K) {
  Intrinsics in;
  const ImageHeader h = ReadImageHeader(path);
  in.width = h.width;
  in.height = h.height;
  in.fx = K(0, 0); in.fy = K(1, 1); in.cx = K(0, 2); in.cy = K(1, 2);
  return in;
}

bool InRange(int idx, const SelectOptions& s) {
  return idx >= s.first && (s.last < 0 || idx <= s.last) && (idx - s.first) % std::max(1, s.every) == 0;
}

}  // namespace

GroundTruth Select(const GroundTruth& gt, const SelectOptions& sel) {
  GroundTruth out;
  out.source = gt.source;
  out.surface = gt.surface;
  out.mesh = gt.mesh;
  out.metric = gt.metric;
  for (size_t i = 0; i < gt.size(); ++i) {
    if (!InRange(int(i), sel)) continue;
    out.names.push_back(gt.names[i]);
    if (i < gt.image_paths.size()) out.image_paths.push_back(gt.image_paths[i]);
    out.intrinsics.push_back(gt.intrinsics[i]);
    out.poses.push_back(gt.poses[i]);
    if (gt.HasDepth()) out.depth.push_back(gt.depth[i]);
  }
  return out;
}

GroundTruth LoadMiddlebury(const std::string& spec, const SelectOptions& sel) {
  std::string par = spec;
  if (fs::is_directory(spec)) {
    par.clear();
    for (const auto& e : fs::directory_iterator(spec))
      if (e.path().filename().string().size() > 8 && e.path().string().rfind("_par.txt") == e.path().string().size() - 8) par = e.path().string();
    if (par.empty()) Fail(spec, "no *_par.txt file", "give a Middlebury multi-view folder");
  }
  const std::string dir = fs::path(par).parent_path().string();
  auto lines = ReadLines(par);
  if (lines.empty()) Fail(par, "is empty", "give a Middlebury *_par.txt file");
  int count = 0;
  try { count = std::stoi(lines[0]); } catch (...) { Fail(par, "first line is not the image count", "check the file"); }
  if (count < 0 || int(lines.size()) < count + 1) Fail(par, "has fewer lines than its image count " + std::to_string(count), "check the file");
  GroundTruth gt;
  gt.source = par;
  for (int i = 0; i < count; ++i) {
    std::istringstream ls(lines[i + 1]);
    std::string name;
    double v[21];
    ls >> name;
    for (double& x : v)
      if (!(ls >> x)) Fail(par, "line " + std::to_string(i + 2) + " has fewer than 21 numbers", "check the file");
    Eigen::Matrix3d K, R;
    Eigen::Vector3d t(v[18], v[19], v[20]);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) { K(r, c) = v[3 * r + c]; R(r, c) = v[9 + 3 * r + c]; }
    gt.names.push_back(name);
    gt.image_paths.push_back(dir + "/" + name);
    gt.intrinsics.push_back(IntrinsicsFromImage(dir + "/" + name, K));
    gt.poses.push_back(Pose::FromWorldToCamera(R, t));
  }
  return Select(gt, sel);
}

GroundTruth Load7Scenes(const std::string& dir, const SelectOptions& sel) {
  std::vector<std::string> stems;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("frame-", 0) == 0 && n.find(".pose.txt") != std::string::npos) stems.push_back(n.substr(0, n.find(".pose.txt")));
  }
  std::sort(stems.begin(), stems.end());
  if (stems.empty()) Fail(dir, "has no frame-N.pose.txt files", "give a 7-Scenes style RGB-D folder");
  Eigen::Matrix3d K;
  K << 585, 0, 320, 0, 585, 240, 0, 0, 1;
  const std::string kfile = dir + "/camera-intrinsics.txt";
  if (PathExists(kfile)) {
    std::ifstream f(kfile);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        if (!(f >> K(r, c))) Fail(kfile, "needs 9 numbers (a 3x3 K)", "check the file");
  }
  GroundTruth gt;
  gt.source = dir;
  for (size_t i = 0; i < stems.size(); ++i) {
    if (!InRange(int(i), sel)) continue;
    std::string img = dir + "/" + stems[i] + ".color.jpg";
    if (!PathExists(img)) img = dir + "/" + stems[i] + ".color.png";
    if (!PathExists(img)) Fail(dir + "/" + stems[i] + ".color.jpg", "missing", "every pose needs its colour image");
    std::ifstream pf(dir + "/" + stems[i] + ".pose.txt");
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c)
        if (!(pf >> m(r, c))) Fail(dir + "/" + stems[i] + ".pose.txt", "needs 16 numbers (a 4x4 camera-to-world matrix)", "check the file");
    if (!m.allFinite()) Fail(dir + "/" + stems[i] + ".pose.txt", "holds NaN/inf (tracking failure)", "drop that frame");
    gt.names.push_back(fs::path(img).filename().string());
    gt.image_paths.push_back(img);
    gt.intrinsics.push_back(IntrinsicsFromImage(img, K));
    Pose pose = Pose::FromMatrix(m);
    pose.R = NearestRotation(pose.R);  // KinectFusion poses are orthonormal to ~1e-4 only
    gt.poses.push_back(pose);
    if (sel.with_depth) {
      const std::string dp = dir + "/" + stems[i] + ".depth.png";
      cv::Mat d16 = cv::imread(dp, cv::IMREAD_ANYDEPTH);
      if (d16.empty() || d16.depth() != CV_16U) Fail(dp, "missing or not a 16-bit depth PNG", "every frame needs its depth map");
      cv::Mat d;
      d16.convertTo(d, CV_32F, 1.0 / 1000.0);
      d.setTo(0, d16 == 65535);
      gt.depth.push_back(d);
    }
  }
  return gt;
}

GroundTruth LoadTum(const std::string& dir, const SelectOptions& sel) {
  auto read_list = [&](const std::string& f) {
    std::vector<std::pair<double, std::vector<std::string>>> out;
    for (const auto& l : ReadLines(dir + "/" + f)) {
      if (l.empty() || l[0] == '#') continue;
      std::istringstream ls(l);
      double ts;
      if (!(ls >> ts)) continue;
      std::vector<std::string> rest;
      std::string w;
      while (ls >> w) rest.push_back(w);
      out.push_back({ts, rest});
    }
    return out;
  };
  const auto rgb = read_list("rgb.txt");
  const auto depth = PathExists(dir + "/depth.txt") ? read_list("depth.txt") : decltype(rgb){};
  const auto gtp = read_list("groundtruth.txt");
  if (rgb.empty() || gtp.empty()) Fail(dir, "rgb.txt or groundtruth.txt is empty", "give a TUM RGB-D folder");
  auto nearest = [](const auto& list, double t) {
    int best = -1;
    double bd = 1e30;
    for (int i = 0; i < int(list.size()); ++i) {
      const double d = std::abs(list[i].first - t);
      if (d < bd) { bd = d; best = i; }
    }
    return std::make_pair(best, bd);
  };
  Eigen::Matrix3d K;
  K << 525, 0, 319.5, 0, 525, 239.5, 0, 0, 1;  // TUM's default ROS intrinsics
  if (PathExists(dir + "/intrinsics.txt")) {
    std::ifstream f(dir + "/intrinsics.txt");
    double fx, fy, cx, cy;
    if (f >> fx >> fy >> cx >> cy) K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  }
  GroundTruth gt;
  gt.source = dir;
  int idx = -1;
  for (const auto& [ts, rest] : rgb) {
    if (rest.empty()) continue;
    auto [gi, gd] = nearest(gtp, ts);
    if (gi < 0 || gd > 0.02 || gtp[gi].second.size() < 7) continue;  // 20 ms association window
    ++idx;
    if (!InRange(idx, sel)) continue;
    const auto& g = gtp[gi].second;
    double v[7];
    for (int k = 0; k < 7; ++k) {
      char* end = nullptr;
      v[k] = std::strtod(g[k].c_str(), &end);
      if (end == g[k].c_str() || *end || !std::isfinite(v[k]))
        Fail(dir + "/groundtruth.txt", "pose at time " + std::to_string(gtp[gi].first) + " has a non-numeric value '" + g[k] + "'",
             "each line must be: timestamp tx ty tz qx qy qz qw");
    }
    Pose p;
    p.t = {v[0], v[1], v[2]};
    p.R = Eigen::Quaterniond(v[6], v[3], v[4], v[5]).normalized().toRotationMatrix();
    const std::string img = dir + "/" + rest[0];
    gt.names.push_back(fs::path(img).filename().string());
    gt.image_paths.push_back(img);
    Intrinsics in;
    in.width = 640; in.height = 480;
    if (PathExists(img)) in = IntrinsicsFromImage(img, K);
    else { in.fx = K(0, 0); in.fy = K(1, 1); in.cx = K(0, 2); in.cy = K(1, 2); }
    gt.intrinsics.push_back(in);
    gt.poses.push_back(p);
    if (sel.with_depth && !depth.empty()) {
      auto [di, dd] = nearest(depth, ts);
      cv::Mat d16 = di >= 0 && dd < 0.02 ? cv::imread(dir + "/" + depth[di].second[0], cv::IMREAD_ANYDEPTH) : cv::Mat();
      cv::Mat d;
      if (!d16.empty()) d16.convertTo(d, CV_32F, 1.0 / 5000.0);
      else d = cv::Mat::zeros(in.height, in.width, CV_32F);
      gt.depth.push_back(d);
    }
  }
  if (gt.size() == 0) Fail(dir, "no rgb frame has a ground-truth pose within 20 ms", "check the timestamps");
  return gt;
}

static void ReadCamTxt(const std::string& path, Eigen::Matrix4d* extr, Eigen::Matrix3d* K) {
  std::ifstream f(path);
  if (!f) Fail(path, "cannot open", "check the DTU Cameras folder");
  std::string w;
  f >> w;
  if (w != "extrinsic") Fail(path, "does not start with 'extrinsic'", "give an MVSNet-layout cam file");
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      if (!(f >> (*extr)(r, c))) Fail(path, "extrinsic needs 16 numbers", "check the file");
  f >> w;
  if (w != "intrinsic") Fail(path, "lacks the 'intrinsic' block", "check the file");
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (!(f >> (*K)(r, c))) Fail(path, "intrinsic needs 9 numbers", "check the file");
}

GroundTruth LoadDtuMvsnet(const std::string& dir, const SelectOptions& sel) {
  std::string cams = dir + "/Cameras";
  if (!PathExists(cams)) cams = dir + "/cams";
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(cams))
    if (e.path().string().find("_cam.txt") != std::string::npos) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (files.empty()) Fail(cams, "has no *_cam.txt files", "give a DTU folder in the MVSNet layout");
  std::vector<std::string> imgs;
  for (const char* sub : {"images", "Rectified", "image"}) {
    if (!PathExists(dir + "/" + std::string(sub))) continue;
    for (const auto& e : fs::directory_iterator(dir + "/" + std::string(sub)))
      if (HasImageExtension(e.path().string())) imgs.push_back(e.path().string());
    break;
  }
  std::sort(imgs.begin(), imgs.end());
  GroundTruth gt;
  gt.source = dir;
  for (size_t i = 0; i < files.size(); ++i) {
    if (!InRange(int(i), sel)) continue;
    Eigen::Matrix4d E;
    Eigen::Matrix3d K;
    ReadCamTxt(files[i], &E, &K);
    const std::string img = i < imgs.size() ? imgs[i] : "";
    gt.names.push_back(img.empty() ? fs::path(files[i]).stem().string() : fs::path(img).filename().string());
    gt.image_paths.push_back(img);
    Intrinsics in;
    if (!img.empty()) in = IntrinsicsFromImage(img, K);
    else { in.width = int(2 * K(0, 2) + 1); in.height = int(2 * K(1, 2) + 1); in.fx = K(0, 0); in.fy = K(1, 1); in.cx = K(0, 2); in.cy = K(1, 2); }
    gt.intrinsics.push_back(in);
    gt.poses.push_back(Pose::FromWorldToCamera(E.topLeftCorner<3, 3>(), E.topRightCorner<3, 1>()));
  }
  for (const char* ref : {"/stl.ply", "/gt.ply", "/points.ply"})
    if (PathExists(dir + ref)) gt.surface = ReadPlyCloud(dir + ref);
  return gt;
}

namespace {
// P = K [R | t] by OpenCV's RQ decomposition (cv::decomposeProjectionMatrix), K normalised to
// K(2,2) = 1 with a positive diagonal.
void DecomposeProjection(const Eigen::Matrix4d& P, const std::string& what, Eigen::Matrix3d* K, Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  cv::Matx34d p;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) p(r, c) = P(r, c);
  cv::Mat k, rot, c4;
  cv::decomposeProjectionMatrix(cv::Mat(p), k, rot, c4);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      (*K)(r, c) = k.at<double>(r, c);
      (*R)(r, c) = rot.at<double>(r, c);
    }
  if (std::abs(c4.at<double>(3)) < 1e-300) Fail(what, "projection matrix has its centre at infinity", "check the npz");
  const Eigen::Vector3d centre(c4.at<double>(0) / c4.at<double>(3), c4.at<double>(1) / c4.at<double>(3), c4.at<double>(2) / c4.at<double>(3));
  // OpenCV leaves signs to K; make its diagonal positive (R absorbs them, and stays a rotation).
  for (int i = 0; i < 3; ++i)
    if ((*K)(i, i) < 0) {
      K->col(i) *= -1;
      R->row(i) *= -1;
    }
  if (R->determinant() < 0) *R = -*R;
  *K /= (*K)(2, 2);
  *t = -(*R) * centre;
}

Eigen::Matrix4d Mat4FromNpy(const NpyArray& a, const std::string& what) {
  if (a.NumElements() < 12) Fail(what, "expected a 4x4 (or 3x4) matrix", "check the npz");
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const int rows = a.NumElements() >= 16 ? 4 : 3;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < 4; ++c) {
      const size_t k = size_t(r) * 4 + c;
      m(r, c) = a.dtype == "<f8" ? reinterpret_cast<const double*>(a.data.data())[k] : reinterpret_cast<const float*>(a.data.data())[k];
    }
  return m;
}
}  // namespace

GroundTruth LoadDtuNeus(const std::string& dir, const SelectOptions& sel) {
  const std::string npz = dir + "/cameras_sphere.npz";
  auto arrays = ReadNpz(npz);
  std::vector<std::string> imgs;
  for (const char* sub : {"image", "images"}) {
    if (!PathExists(dir + "/" + std::string(sub))) continue;
    for (const auto& e : fs::directory_iterator(dir + "/" + std::string(sub)))
      if (HasImageExtension(e.path().string())) imgs.push_back(e.path().string());
    break;
  }
  std::sort(imgs.begin(), imgs.end());
  GroundTruth gt;
  gt.source = dir;
  for (int i = 0;; ++i) {
    auto it = arrays.find("world_mat_" + std::to_string(i));
    if (it == arrays.end()) break;
    if (!InRange(i, sel)) continue;
    Eigen::Matrix4d P = Mat4FromNpy(it->second, npz);
    auto sit = arrays.find("scale_mat_" + std::to_string(i));
    // The reference frame is the one the scale matrix maps into the unit sphere from: use
    // P * S so poses live in the normalised (sphere) frame, as NeuS evaluates.
    if (sit != arrays.end()) P = P * Mat4FromNpy(sit->second, npz);
    Eigen::Matrix3d K, R;
    Eigen::Vector3d t;
    DecomposeProjection(P, npz, &K, &R, &t);
    const std::string img = size_t(i) < imgs.size() ? imgs[i] : "";
    gt.names.push_back(img.empty() ? "frame_" + std::to_string(i) : fs::path(img).filename().string());
    gt.image_paths.push_back(img);
    Intrinsics in;
    if (!img.empty()) in = IntrinsicsFromImage(img, K);
    else { in.width = int(2 * K(0, 2) + 1); in.height = int(2 * K(1, 2) + 1); in.fx = K(0, 0); in.fy = K(1, 1); in.cx = K(0, 2); in.cy = K(1, 2); }
    gt.intrinsics.push_back(in);
    gt.poses.push_back(Pose::FromWorldToCamera(R, t));
  }
  if (gt.size() == 0) Fail(npz, "has no world_mat_0", "give cameras_sphere.npz from the NeuS/IDR layout");
  gt.metric = false;
  return gt;
}

GroundTruth LoadTransformsJson(const std::string& path, const SelectOptions& sel) {
  const nlohmann::json j = ReadJsonFile(path);
  const std::string dir = fs::path(path).parent_path().string();
  GroundTruth gt;
  gt.source = path;
  try {
    const auto& frames = j.at("frames");
    for (int i = 0; i < int(frames.size()); ++i) {
      if (!InRange(i, sel)) continue;
      const auto& f = frames[i];
      std::string fp = f.at("file_path");
      std::string img = dir + "/" + fp;
      if (!fs::path(fp).has_extension())
        for (const char* ext : {".png", ".jpg"})
          if (PathExists(img + ext)) { img += ext; break; }
      Eigen::Matrix4d m;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m(r, c) = f.at("transform_matrix").at(r).at(c).get<double>();
      // OpenGL camera (x right, y up, z back) to OpenCV (x right, y down, z forward).
      m.col(1) *= -1;
      m.col(2) *= -1;
      Intrinsics in;
      in.width = f.value("w", j.value("w", 0));
      in.height = f.value("h", j.value("h", 0));
      if ((in.width == 0 || in.height == 0) && PathExists(img)) {
        const ImageHeader h = ReadImageHeader(img);
        in.width = h.width;
        in.height = h.height;
      }
      if (in.width == 0) Fail(path, "frame " + std::to_string(i) + " has no size (w, h) and no readable image", "add w and h");
      if (j.contains("fl_x") || f.contains("fl_x")) {
        in.fx = f.value("fl_x", j.value("fl_x", 0.0));
        in.fy = f.value("fl_y", j.value("fl_y", in.fx));
      } else {
        const double ax = j.at("camera_angle_x");
        in.fx = in.fy = 0.5 * in.width / std::tan(0.5 * ax);
      }
      in.cx = f.value("cx", j.value("cx", in.width / 2.0)) - 0.5;  // NeRF convention: centre of pixel (0,0) is 0.5
      in.cy = f.value("cy", j.value("cy", in.height / 2.0)) - 0.5;
      gt.names.push_back(fs::path(img).filename().string());
      gt.image_paths.push_back(img);
      gt.intrinsics.push_back(in);
      gt.poses.push_back(Pose::FromMatrix(m));
    }
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("malformed transforms.json (") + e.what() + ")", "check the file");
  }
  gt.metric = false;
  return gt;
}

GroundTruth LoadPlainPoses(const std::string& path, const SelectOptions& sel) {
  GroundTruth gt;
  gt.source = path;
  const std::string dir = fs::path(path).parent_path().string();
  int idx = -1, line_no = 0;
  for (const auto& l : ReadLines(path)) {
    ++line_no;
    if (l.empty() || l[0] == '#') continue;
    std::istringstream ls(l);
    std::string name;
    double v[20];
    ls >> name;
    for (double& x : v)
      if (!(ls >> x)) Fail(path, "line " + std::to_string(line_no) + " needs a name and 20 numbers (fx fy cx cy + 4x4)", "check the file");
    ++idx;
    if (!InRange(idx, sel)) continue;
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m(r, c) = v[4 + 4 * r + c];
    if (v[0] <= 0 || v[1] <= 0) Fail(path, "line " + std::to_string(line_no) + " has a non-positive focal", "fix the intrinsics");
    Intrinsics in;
    in.fx = v[0]; in.fy = v[1]; in.cx = v[2]; in.cy = v[3];
    in.width = int(std::lround(2 * v[2] + 1));
    in.height = int(std::lround(2 * v[3] + 1));
    const std::string img = dir + "/" + name;
    if (PathExists(img)) {
      const ImageHeader h = ReadImageHeader(img);
      in.width = h.width;
      in.height = h.height;
    }
    gt.names.push_back(name);
    gt.image_paths.push_back(img);
    gt.intrinsics.push_back(in);
    gt.poses.push_back(Pose::FromMatrix(m));
  }
  return gt;
}

GroundTruth LoadGroundTruth(const std::string& spec_in, SelectOptions sel) {
  std::string spec = spec_in;
  const auto q = spec.find('?');
  if (q != std::string::npos) {
    std::istringstream qs(spec.substr(q + 1));
    std::string kv;
    while (std::getline(qs, kv, '&')) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos) continue;
      const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
      try {
        if (k == "every") sel.every = std::stoi(v);
        if (k == "frames") {
          const auto dash = v.find('-');
          sel.first = std::stoi(v.substr(0, dash));
          if (dash != std::string::npos && dash + 1 < v.size()) sel.last = std::stoi(v.substr(dash + 1));
        }
      } catch (const std::exception&) {
        Fail(spec_in, "option '" + kv + "' is not a number", "write ?every=N&frames=A-B with integers");
      }
      if (sel.every < 1) Fail(spec_in, "every must be at least 1", "write ?every=N with N >= 1");
    }
    spec = spec.substr(0, q);
  }
  if (!PathExists(spec)) Fail(spec, "does not exist", "give a ground-truth folder or file with --gt");
  if (fs::is_regular_file(spec)) {
    const std::string n = fs::path(spec).filename().string();
    if (n == "transforms.json" || fs::path(spec).extension() == ".json") return LoadTransformsJson(spec, sel);
    if (n.size() > 8 && n.substr(n.size() - 8) == "_par.txt") return LoadMiddlebury(spec, sel);
    if (fs::path(spec).extension() == ".txt") return LoadPlainPoses(spec, sel);
    Fail(spec, "is not a known ground-truth file", "give transforms.json, *_par.txt, a poses .txt or a dataset folder");
  }
  if (PathExists(spec + "/cameras.json") && PathExists(spec + "/depth")) return Select(LoadSynthetic(spec), sel);
  if (PathExists(spec + "/transforms.json")) return LoadTransformsJson(spec + "/transforms.json", sel);
  if (PathExists(spec + "/groundtruth.txt") && PathExists(spec + "/rgb.txt")) return LoadTum(spec, sel);
  if (PathExists(spec + "/cameras_sphere.npz")) return LoadDtuNeus(spec, sel);
  if (PathExists(spec + "/Cameras") || PathExists(spec + "/cams")) return LoadDtuMvsnet(spec, sel);
  if (PathExists(spec + "/cameras.txt") || PathExists(spec + "/cameras.bin")) return LoadColmapModel(spec, sel);
  if (IsRobovisionCapture(spec)) return LoadRobovision(spec, sel);
  for (const auto& e : fs::directory_iterator(spec)) {
    const std::string n = e.path().filename().string();
    if (n.size() > 8 && n.substr(n.size() - 8) == "_par.txt") return LoadMiddlebury(e.path().string(), sel);
    if (n.rfind("frame-", 0) == 0 && n.find(".pose.txt") != std::string::npos) return Load7Scenes(spec, sel);
  }
  Fail(spec, "matches no known ground-truth layout", "see docs/datasets.md for the formats dage reads");
}

}  // namespace dage
