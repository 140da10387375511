// The Robovision multi-view benchmark layout: image_cameraNN.png, HALCON camera parameter files
// intrinsics_cameraNN.txt (Focus in metres, Sx/Sy in metres per pixel, Cx/Cy in pixels) and
// extrinsics_cameraNN.txt (a row-major 3x4 [R | C]: camera-to-world rotation, centre in metres),
// with reference.ply, a reference surface in the same frame.
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>

#include "base/path_exists.h"
#include "base/error.h"
#include "datasets/loaders.h"
#include "export/ply_io.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

// "Name:short:\tvalue;" lines of a HALCON parameter file.
std::map<std::string, double> ReadHalconParameters(const std::string& path) {
  std::ifstream f(path);
  if (!f) Fail(path, "cannot open camera parameter file", "check the capture folder");
  std::map<std::string, double> values;
  static const std::regex line_re(R"(^\s*([A-Za-z][A-Za-z0-9]*):[A-Za-z0-9]*:\s*([-+0-9.eE]+)\s*;)");
  std::string line;
  std::smatch m;
  while (std::getline(f, line))
    if (std::regex_search(line, m, line_re)) values[m[1]] = std::stod(m[2]);
  return values;
}

double Required(const std::map<std::string, double>& v, const std::string& key, const std::string& path) {
  const auto it = v.find(key);
  if (it == v.end()) Fail(path, "has no " + key + " parameter", "give a HALCON camera parameter file (Focus, Sx, Sy, Cx, Cy, ImageWidth, ImageHeight)");
  return it->second;
}

}  // namespace

bool IsRobovisionCapture(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return false;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().filename().string().rfind("intrinsics_camera", 0) == 0) return true;
  return false;
}

GroundTruth LoadRobovision(const std::string& dir, const SelectOptions& sel) {
  std::vector<std::string> ids;  // "01", "02", ... from intrinsics_cameraNN.txt
  static const std::regex name_re(R"(^intrinsics_camera(\w+)\.txt$)");
  for (const auto& e : fs::directory_iterator(dir)) {
    std::smatch m;
    const std::string n = e.path().filename().string();
    if (std::regex_match(n, m, name_re)) ids.push_back(m[1]);
  }
  std::sort(ids.begin(), ids.end());
  if (ids.empty()) Fail(dir, "has no intrinsics_cameraNN.txt", "give a Robovision capture folder");
  GroundTruth gt;
  gt.source = dir;
  for (int i = 0; i < int(ids.size()); ++i) {
    if (i < sel.first || (sel.last >= 0 && i > sel.last) || (i - sel.first) % std::max(1, sel.every) != 0) continue;
    const std::string ipath = dir + "/intrinsics_camera" + ids[i] + ".txt";
    const auto p = ReadHalconParameters(ipath);
    const double focus = Required(p, "Focus", ipath), sx = Required(p, "Sx", ipath), sy = Required(p, "Sy", ipath);
    for (const char* k : {"Poly1", "Poly2", "Poly3", "Poly4", "Poly5", "Kappa"})
      if (p.count(k) && p.at(k) != 0) Fail(ipath, std::string("has lens distortion (") + k + " != 0)", "undistort the images first");
    Intrinsics in;
    in.fx = focus / sx;
    in.fy = focus / sy;
    in.cx = Required(p, "Cx", ipath);
    in.cy = Required(p, "Cy", ipath);
    in.width = int(Required(p, "ImageWidth", ipath));
    in.height = int(Required(p, "ImageHeight", ipath));
    if (!(in.fx > 0) || !(in.fy > 0)) Fail(ipath, "gives a non-positive focal length", "check Focus, Sx and Sy");
    const std::string epath = dir + "/extrinsics_camera" + ids[i] + ".txt";
    std::ifstream ef(epath);
    if (!ef) Fail(epath, "cannot open", "each intrinsics_cameraNN.txt needs its extrinsics_cameraNN.txt");
    double v[12];
    for (double& x : v)
      if (!(ef >> x)) Fail(epath, "needs 12 numbers (a row-major 3x4 [R | C])", "check the file");
    Eigen::Matrix3d R;
    Eigen::Vector3d C;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = v[4 * r + c];
      C(r) = v[4 * r + 3];
    }
    if (std::abs(R.determinant() - 1.0) > 1e-3) Fail(epath, "has a rotation with determinant " + std::to_string(R.determinant()), "check the file");
    // Re-orthonormalise the six-digit rotation.
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    R = svd.matrixU() * svd.matrixV().transpose();
    Pose pose;
    pose.R = R;
    pose.t = C;
    const std::string name = "image_camera" + ids[i] + ".png";
    gt.names.push_back(name);
    gt.image_paths.push_back(dir + "/" + name);
    gt.intrinsics.push_back(in);
    gt.poses.push_back(pose);
  }
  if (PathExists(dir + "/reference.ply")) gt.surface = ReadPlyCloud(dir + "/reference.ply");
  gt.metric = true;
  return gt;
}

}  // namespace dage
