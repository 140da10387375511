#include "scene/json_utils.h"

#include <cmath>
#include <stdexcept>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {

DistortionModel DistortionModelFromColmapName(const std::string& name) {
  if (name == "SIMPLE_PINHOLE" || name == "PINHOLE") return DistortionModel::kNone;
  if (name == "SIMPLE_RADIAL") return DistortionModel::kSimpleRadial;
  if (name == "RADIAL") return DistortionModel::kRadial;
  if (name == "OPENCV") return DistortionModel::kOpenCV;
  throw std::invalid_argument("unknown COLMAP camera model '" + name + "'");
}

nlohmann::json ToJson(const Intrinsics& in) {
  nlohmann::json j = {{"width", in.width}, {"height", in.height}, {"fx", in.fx}, {"fy", in.fy}, {"cx", in.cx}, {"cy", in.cy}};
  const char* names[] = {"none", "simple_radial", "radial", "opencv"};
  j["distortion"] = names[int(in.distortion)];
  j["distortion_params"] = in.distortion_params;
  return j;
}

Intrinsics IntrinsicsFromJson(const nlohmann::json& j) {
  Intrinsics in;
  in.width = j.at("width");
  in.height = j.at("height");
  in.fx = j.at("fx"); in.fy = j.at("fy"); in.cx = j.at("cx"); in.cy = j.at("cy");
  const std::string d = j.value("distortion", "none");
  // An unknown name is an error, not a silent "none": the pixels would be mapped wrongly.
  if (d == "none") in.distortion = DistortionModel::kNone;
  else if (d == "simple_radial") in.distortion = DistortionModel::kSimpleRadial;
  else if (d == "radial") in.distortion = DistortionModel::kRadial;
  else if (d == "opencv") in.distortion = DistortionModel::kOpenCV;
  else throw nlohmann::json::type_error::create(302, "unknown distortion model '" + d + "' (use none, simple_radial, radial or opencv)", &j);
  if (j.contains("distortion_params")) in.distortion_params = j["distortion_params"].get<std::vector<double>>();
  const size_t need = size_t(LensParameterCount(in.distortion));
  if (in.distortion_params.size() != need)
    throw nlohmann::json::type_error::create(302, "distortion model '" + d + "' takes " + std::to_string(need) +
                                                      " parameters, got " + std::to_string(in.distortion_params.size()), &j);
  return in;
}

nlohmann::json ToJson(const Pose& p) {
  nlohmann::json rows = nlohmann::json::array();
  const Eigen::Matrix4d m = p.Matrix();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

Pose PoseFromJson(const nlohmann::json& j) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = j.at(r).at(c).get<double>();
  return Pose::FromMatrix(m);
}

nlohmann::json ReadJsonFile(const std::string& path) {
  const std::string text = ReadFile(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    Fail(path, std::string("invalid JSON (") + e.what() + ")", "fix or delete the file and re-run");
  }
}

}  // namespace dage
