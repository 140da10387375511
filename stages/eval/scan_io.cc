#include "stages/eval/scan_io.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "base/error.h"
#include "export/ply_io.h"

namespace dage {
namespace fs = std::filesystem;

TriangleMesh ReadStl(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) Fail(path, "cannot be read", "check the path");
  const std::string data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  TriangleMesh m;
  auto add = [&m](const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
    const int k = int(m.vertices.size());
    m.vertices.insert(m.vertices.end(), {a, b, c});
    m.faces.push_back({k, k + 1, k + 2});
  };
  // Binary: 80-byte header, a triangle count, 50 bytes per triangle. Some binary files start
  // with "solid" too, so the size decides.
  if (data.size() >= 84) {
    uint32_t n = 0;
    std::memcpy(&n, data.data() + 80, 4);
    if (data.size() == 84 + size_t(n) * 50) {
      for (uint32_t i = 0; i < n; ++i) {
        float v[12];
        std::memcpy(v, data.data() + 84 + size_t(i) * 50, sizeof v);
        add({v[3], v[4], v[5]}, {v[6], v[7], v[8]}, {v[9], v[10], v[11]});
      }
      return m;
    }
  }
  if (data.rfind("solid", 0) != 0) Fail(path, "is neither a binary nor an ASCII STL file", "re-export it as STL or PLY");
  std::istringstream in(data);
  std::string w;
  std::vector<Eigen::Vector3f> tri;
  while (in >> w) {
    if (w != "vertex") continue;
    Eigen::Vector3f v;
    if (!(in >> v.x() >> v.y() >> v.z())) Fail(path, "has a malformed vertex line", "re-export the file");
    tri.push_back(v);
    if (tri.size() == 3) {
      add(tri[0], tri[1], tri[2]);
      tri.clear();
    }
  }
  return m;
}

PointCloud SampleMesh(const TriangleMesh& mesh, int samples, unsigned seed) {
  PointCloud out;
  std::vector<double> cumulative;
  cumulative.reserve(mesh.faces.size());
  double total = 0;
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3f &a = mesh.vertices[f[0]], &b = mesh.vertices[f[1]], &c = mesh.vertices[f[2]];
    total += 0.5 * double((b - a).cross(c - a).norm());
    cumulative.push_back(total);
  }
  if (total <= 0 || samples <= 0) return out;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  out.points.reserve(samples);
  out.normals.reserve(samples);
  for (int s = 0; s < samples; ++s) {
    const size_t k = std::min(cumulative.size() - 1, size_t(std::lower_bound(cumulative.begin(), cumulative.end(), u(rng) * total) - cumulative.begin()));
    const auto& f = mesh.faces[k];
    const Eigen::Vector3f &a = mesh.vertices[f[0]], &b = mesh.vertices[f[1]], &c = mesh.vertices[f[2]];
    // Uniform point in a triangle: reflect the unit square's upper half onto the lower.
    double r1 = u(rng), r2 = u(rng);
    if (r1 + r2 > 1) { r1 = 1 - r1; r2 = 1 - r2; }
    out.points.push_back(a + float(r1) * (b - a) + float(r2) * (c - a));
    out.normals.push_back((b - a).cross(c - a).normalized());
  }
  return out;
}

PointCloud LoadScanPoints(const std::string& path, int mesh_samples) {
  if (!fs::exists(path)) Fail(path, "does not exist", "give the scan as a PLY or STL file");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  TriangleMesh m;
  if (ext == ".stl") m = ReadStl(path);
  else if (ext == ".ply") m = ReadPlyMesh(path);
  else Fail(path, "has an unknown scan format", "give a .ply or .stl file");
  PointCloud c;
  if (!m.faces.empty()) {
    c = SampleMesh(m, mesh_samples, 7);
  } else {
    c.points = std::move(m.vertices);
    if (m.normals.size() == c.points.size()) c.normals = std::move(m.normals);
    if (m.colors.size() == c.points.size()) c.colors = std::move(m.colors);
  }
  if (c.size() == 0) Fail(path, "holds no points (or only zero-area faces)", "give a non-empty scan");
  for (const auto& p : c.points)
    if (!p.allFinite()) Fail(path, "holds a non-finite coordinate", "clean the scan (NaN or inf vertices)");
  return c;
}

Sim3 ReadTransformFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) Fail(path, "cannot be read", "give a text file with a 4x4 matrix");
  std::vector<double> v;
  double x;
  while (f >> x) v.push_back(x);
  if (v.size() != 16 && v.size() != 12) Fail(path, "holds " + std::to_string(v.size()) + " numbers, not a 4x4 (or 3x4) matrix", "write 16 numbers, row-major");
  Eigen::Matrix3d A;
  Eigen::Vector3d t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) A(r, c) = v[r * 4 + c];
    t(r) = v[r * 4 + 3];
  }
  if (v.size() == 16 && (std::abs(v[12]) + std::abs(v[13]) + std::abs(v[14]) > 1e-9 || std::abs(v[15] - 1) > 1e-9))
    Fail(path, "has a last row other than 0 0 0 1 (a projective matrix)", "give a similarity transform");
  const double det = A.determinant();
  if (!(det > 0)) Fail(path, "has a non-positive determinant (a reflection or a singular matrix)", "give a rotation times a positive scale");
  Sim3 T;
  T.s = std::cbrt(det);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A / T.s, Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.R = svd.matrixU() * svd.matrixV().transpose();
  if ((A / T.s - T.R).norm() > 1e-3) Fail(path, "is not a similarity (shear or anisotropic scale)", "give a rotation times one scale plus a translation");
  T.t = t;
  return T;
}

bool CropVolume::Contains(const Eigen::Vector3f& p) const {
  if (p(axis) < axis_min || p(axis) > axis_max) return false;
  const int a = axis == 0 ? 1 : 0, b = axis == 2 ? 1 : 2;
  const double x = p(a), y = p(b);
  bool inside = false;  // even-odd rule
  for (size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Eigen::Vector2d &pi = polygon[i], &pj = polygon[j];
    if ((pi.y() > y) != (pj.y() > y) && x < (pj.x() - pi.x()) * (y - pi.y()) / (pj.y() - pi.y()) + pi.x()) inside = !inside;
  }
  return inside;
}

CropVolume ReadCropVolume(const std::string& path) {
  std::ifstream f(path);
  if (!f) Fail(path, "cannot be read", "give a Tanks and Temples crop file (SelectionPolygonVolume JSON)");
  CropVolume v;
  try {
    const nlohmann::json j = nlohmann::json::parse(f);
    std::string axis = j.at("orthogonal_axis").get<std::string>();
    std::transform(axis.begin(), axis.end(), axis.begin(), ::toupper);
    if (axis != "X" && axis != "Y" && axis != "Z") Fail(path, "has orthogonal_axis \"" + axis + "\"", "use X, Y or Z");
    v.axis = axis[0] - 'X';
    v.axis_min = j.at("axis_min").get<double>();
    v.axis_max = j.at("axis_max").get<double>();
    const int a = v.axis == 0 ? 1 : 0, b = v.axis == 2 ? 1 : 2;
    for (const auto& q : j.at("bounding_polygon")) v.polygon.emplace_back(q.at(a).get<double>(), q.at(b).get<double>());
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("is not a valid crop volume: ") + e.what(), "give Open3D's SelectionPolygonVolume JSON (axis_min, axis_max, bounding_polygon, orthogonal_axis)");
  }
  if (v.polygon.size() < 3) Fail(path, "has a bounding polygon of fewer than 3 points", "give the crop volume's polygon");
  if (!(v.axis_max > v.axis_min)) Fail(path, "has axis_max not above axis_min", "fix the crop range");
  return v;
}

PointCloud Crop(const PointCloud& in, const CropVolume& volume) {
  PointCloud o;
  for (size_t i = 0; i < in.size(); ++i) {
    if (!volume.Contains(in.points[i])) continue;
    o.points.push_back(in.points[i]);
    if (in.HasNormals()) o.normals.push_back(in.normals[i]);
    if (in.HasColors()) o.colors.push_back(in.colors[i]);
    if (in.confidence.size() == in.size()) o.confidence.push_back(in.confidence[i]);
  }
  return o;
}

}  // namespace dage
