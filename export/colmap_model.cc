#include "export/colmap_model.h"

#include <Eigen/Geometry>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {
namespace fs = std::filesystem;

namespace {
const char* kModels[] = {"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV"};
const int kNumParams[] = {3, 4, 4, 5, 8};
constexpr uint64_t kInvalid64 = std::numeric_limits<uint64_t>::max();

template <typename T>
void Put(std::string& s, T v) { s.append(reinterpret_cast<const char*>(&v), sizeof(T)); }

class Reader {
 public:
  Reader(std::string path) : path_(std::move(path)), data_(ReadFile(path_)) {}
  template <typename T>
  T Get() {
    if (pos_ + sizeof(T) > data_.size()) Fail(path_, "is truncated (ends at byte " + std::to_string(data_.size()) + ")", "re-export the model");
    T v;
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string GetString() {
    const size_t end = data_.find('\0', pos_);
    if (end == std::string::npos) Fail(path_, "is truncated inside an image name", "re-export the model");
    std::string s = data_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return s;
  }
  // Guards counts against the bytes left so a corrupt count cannot trigger a huge allocation.
  uint64_t Count(size_t min_bytes_each) {
    const uint64_t n = Get<uint64_t>();
    if (min_bytes_each && n > (data_.size() - pos_) / min_bytes_each) Fail(path_, "has a count (" + std::to_string(n) + ") larger than the file can hold", "re-export the model");
    return n;
  }
  bool AtEnd() const { return pos_ == data_.size(); }
  const std::string& Path() const { return path_; }

 private:
  std::string path_, data_;
  size_t pos_ = 0;
};

std::string Fmt17(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

double MeanObservations(const ColmapModel& m) {
  if (m.images.empty()) return 0;
  size_t obs = 0;
  for (const auto& [id, im] : m.images)
    for (const auto& p : im.points2d) obs += p.point3d_id >= 0;
  return double(obs) / m.images.size();
}
double MeanTrackLength(const ColmapModel& m) {
  if (m.points.empty()) return 0;
  size_t n = 0;
  for (const auto& [id, p] : m.points) n += p.track.size();
  return double(n) / m.points.size();
}

std::vector<std::string> DataLines(const std::string& path) {
  std::ifstream f(path);
  if (!f) Fail(path, "cannot open", "give a COLMAP model folder");
  std::vector<std::string> out;
  std::string l;
  while (std::getline(f, l)) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    const size_t b = l.find_first_not_of(" \t");
    if (b == std::string::npos || l[b] == '#') continue;
    out.push_back(l);
  }
  return out;
}
}  // namespace

int ColmapModelId(const std::string& name) {
  for (int i = 0; i < 5; ++i)
    if (name == kModels[i]) return i;
  return -1;
}
std::string ColmapModelName(int id) { return id >= 0 && id < 5 ? kModels[id] : ""; }
int ColmapModelNumParams(const std::string& name) {
  const int id = ColmapModelId(name);
  return id < 0 ? -1 : kNumParams[id];
}

void ValidateColmapModel(const ColmapModel& m, const std::string& where) {
  for (const auto& [id, c] : m.cameras) {
    const int np = ColmapModelNumParams(c.model);
    if (np < 0) Fail(where, "camera " + std::to_string(id) + " has unknown model '" + c.model + "'", "use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
    if (int(c.params.size()) != np) Fail(where, "camera " + std::to_string(id) + " has " + std::to_string(c.params.size()) + " parameters, " + c.model + " needs " + std::to_string(np), "fix cameras");
  }
  for (const auto& [id, im] : m.images) {
    if (!m.cameras.count(im.camera_id)) Fail(where, "image " + std::to_string(id) + " names missing camera " + std::to_string(im.camera_id), "fix images/cameras");
    for (size_t k = 0; k < im.points2d.size(); ++k) {
      const auto& p = im.points2d[k];
      if (p.point3d_id < 0) continue;
      auto it = m.points.find(uint64_t(p.point3d_id));
      if (it == m.points.end()) Fail(where, "image " + std::to_string(id) + " point2D " + std::to_string(k) + " names missing 3D point " + std::to_string(p.point3d_id), "fix images/points3D");
    }
  }
  for (const auto& [id, p] : m.points) {
    for (const auto& t : p.track) {
      auto it = m.images.find(t.image_id);
      if (it == m.images.end()) Fail(where, "3D point " + std::to_string(id) + " has a track naming missing image " + std::to_string(t.image_id), "fix points3D/images");
      if (t.point2d_idx >= it->second.points2d.size())
        Fail(where, "3D point " + std::to_string(id) + " names point2D " + std::to_string(t.point2d_idx) + " of image " + std::to_string(t.image_id) + ", which has " + std::to_string(it->second.points2d.size()), "fix points3D/images");
      if (it->second.points2d[t.point2d_idx].point3d_id != int64_t(id))
        Fail(where, "3D point " + std::to_string(id) + " and image " + std::to_string(t.image_id) + " point2D " + std::to_string(t.point2d_idx) + " do not reference each other", "fix points3D/images");
    }
  }
}

void WriteColmapText(const ColmapModel& m, const std::string& dir) {
  fs::create_directories(dir);
  std::ostringstream c;
  c << "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n# Number of cameras: " << m.cameras.size() << "\n";
  for (const auto& [id, cam] : m.cameras) {
    c << id << " " << cam.model << " " << cam.width << " " << cam.height;
    for (double p : cam.params) c << " " << Fmt17(p);
    c << "\n";
  }
  WriteFileAtomically(dir + "/cameras.txt", c.str());
  std::ostringstream i;
  i << "# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
    << "# Number of images: " << m.images.size() << ", mean observations per image: " << MeanObservations(m) << "\n";
  for (const auto& [id, im] : m.images) {
    i << id;
    for (double q : im.qvec) i << " " << Fmt17(q);
    for (double t : im.tvec) i << " " << Fmt17(t);
    i << " " << im.camera_id << " " << im.name << "\n";
    for (size_t k = 0; k < im.points2d.size(); ++k) {
      const auto& p = im.points2d[k];
      i << (k ? " " : "") << Fmt17(p.x) << " " << Fmt17(p.y) << " " << p.point3d_id;
    }
    i << "\n";
  }
  WriteFileAtomically(dir + "/images.txt", i.str());
  std::ostringstream p;
  p << "# 3D point list with one line of data per point:\n#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
    << "# Number of points: " << m.points.size() << ", mean track length: " << MeanTrackLength(m) << "\n";
  for (const auto& [id, pt] : m.points) {
    p << id << " " << Fmt17(pt.xyz[0]) << " " << Fmt17(pt.xyz[1]) << " " << Fmt17(pt.xyz[2]) << " " << int(pt.rgb[0]) << " " << int(pt.rgb[1]) << " "
      << int(pt.rgb[2]) << " " << Fmt17(pt.error);
    for (const auto& t : pt.track) p << " " << t.image_id << " " << t.point2d_idx;
    p << "\n";
  }
  WriteFileAtomically(dir + "/points3D.txt", p.str());
}

void WriteColmapBinary(const ColmapModel& m, const std::string& dir) {
  fs::create_directories(dir);
  std::string c;
  Put<uint64_t>(c, m.cameras.size());
  for (const auto& [id, cam] : m.cameras) {
    Put<uint32_t>(c, id);
    Put<int32_t>(c, ColmapModelId(cam.model));
    Put<uint64_t>(c, cam.width);
    Put<uint64_t>(c, cam.height);
    for (double p : cam.params) Put<double>(c, p);
  }
  WriteFileAtomically(dir + "/cameras.bin", c);
  std::string i;
  Put<uint64_t>(i, m.images.size());
  for (const auto& [id, im] : m.images) {
    Put<uint32_t>(i, id);
    for (double q : im.qvec) Put<double>(i, q);
    for (double t : im.tvec) Put<double>(i, t);
    Put<uint32_t>(i, im.camera_id);
    i += im.name;
    i.push_back('\0');
    Put<uint64_t>(i, im.points2d.size());
    for (const auto& p : im.points2d) {
      Put<double>(i, p.x);
      Put<double>(i, p.y);
      Put<uint64_t>(i, p.point3d_id < 0 ? kInvalid64 : uint64_t(p.point3d_id));
    }
  }
  WriteFileAtomically(dir + "/images.bin", i);
  std::string p;
  Put<uint64_t>(p, m.points.size());
  for (const auto& [id, pt] : m.points) {
    Put<uint64_t>(p, id);
    for (double x : pt.xyz) Put<double>(p, x);
    for (uint8_t v : pt.rgb) Put<uint8_t>(p, v);
    Put<double>(p, pt.error);
    Put<uint64_t>(p, pt.track.size());
    for (const auto& t : pt.track) {
      Put<uint32_t>(p, t.image_id);
      Put<uint32_t>(p, t.point2d_idx);
    }
  }
  WriteFileAtomically(dir + "/points3D.bin", p);
}

ColmapModel ReadColmapBinary(const std::string& dir) {
  ColmapModel m;
  {
    Reader r(dir + "/cameras.bin");
    const uint64_t n = r.Count(24);
    for (uint64_t k = 0; k < n; ++k) {
      ColmapCamera c;
      c.id = r.Get<uint32_t>();
      const int model = r.Get<int32_t>();
      c.model = ColmapModelName(model);
      if (c.model.empty()) Fail(r.Path(), "camera " + std::to_string(c.id) + " has unknown model id " + std::to_string(model), "use SIMPLE_PINHOLE..OPENCV (ids 0-4)");
      c.width = r.Get<uint64_t>();
      c.height = r.Get<uint64_t>();
      for (int q = 0; q < ColmapModelNumParams(c.model); ++q) c.params.push_back(r.Get<double>());
      m.cameras[c.id] = c;
    }
    if (!r.AtEnd()) Fail(r.Path(), "has trailing bytes after its cameras", "re-export the model");
  }
  {
    Reader r(dir + "/images.bin");
    const uint64_t n = r.Count(64);
    for (uint64_t k = 0; k < n; ++k) {
      ColmapImage im;
      im.id = r.Get<uint32_t>();
      for (double& q : im.qvec) q = r.Get<double>();
      for (double& t : im.tvec) t = r.Get<double>();
      im.camera_id = r.Get<uint32_t>();
      im.name = r.GetString();
      const uint64_t np = r.Count(24);
      im.points2d.resize(np);
      for (auto& p : im.points2d) {
        p.x = r.Get<double>();
        p.y = r.Get<double>();
        const uint64_t id = r.Get<uint64_t>();
        p.point3d_id = id == kInvalid64 ? -1 : int64_t(id);
      }
      m.images[im.id] = std::move(im);
    }
    if (!r.AtEnd()) Fail(r.Path(), "has trailing bytes after its images", "re-export the model");
  }
  {
    Reader r(dir + "/points3D.bin");
    const uint64_t n = r.Count(43);
    for (uint64_t k = 0; k < n; ++k) {
      ColmapPoint3D p;
      p.id = r.Get<uint64_t>();
      for (double& x : p.xyz) x = r.Get<double>();
      for (uint8_t& v : p.rgb) v = r.Get<uint8_t>();
      p.error = r.Get<double>();
      const uint64_t tl = r.Count(8);
      p.track.resize(tl);
      for (auto& t : p.track) {
        t.image_id = r.Get<uint32_t>();
        t.point2d_idx = r.Get<uint32_t>();
      }
      m.points[p.id] = std::move(p);
    }
    if (!r.AtEnd()) Fail(r.Path(), "has trailing bytes after its points", "re-export the model");
  }
  ValidateColmapModel(m, dir);
  return m;
}

std::map<uint32_t, ColmapCamera> ReadColmapCamerasText(const std::string& path) {
  std::map<uint32_t, ColmapCamera> cameras;
  const auto cl = DataLines(path);
  for (size_t k = 0; k < cl.size(); ++k) {
    std::istringstream s(cl[k]);
    ColmapCamera c;
    if (!(s >> c.id >> c.model >> c.width >> c.height)) Fail(path, "malformed data line " + std::to_string(k + 1), "re-export the model");
    double v;
    while (s >> v) c.params.push_back(v);
    if (ColmapModelNumParams(c.model) < 0) Fail(path, "camera " + std::to_string(c.id) + " has unknown model '" + c.model + "'", "use SIMPLE_PINHOLE..OPENCV");
    if (int(c.params.size()) != ColmapModelNumParams(c.model))
      Fail(path, "camera " + std::to_string(c.id) + " (" + c.model + ") has " + std::to_string(c.params.size()) + " parameters, not " +
                     std::to_string(ColmapModelNumParams(c.model)), "re-export the model");
    cameras[c.id] = c;
  }
  return cameras;
}

ColmapModel ReadColmapText(const std::string& dir) {
  ColmapModel m;
  auto bad = [&](const std::string& file, size_t line) {
    Fail(dir + "/" + file, "malformed data line " + std::to_string(line + 1), "re-export the model");
  };
  m.cameras = ReadColmapCamerasText(dir + "/cameras.txt");
  // images.txt: two lines per image; the second (points) may be empty, which DataLines drops,
  // so read raw lines here.
  {
    std::ifstream f(dir + "/images.txt");
    if (!f) Fail(dir + "/images.txt", "cannot open", "give a COLMAP model folder");
    std::string l;
    std::vector<std::string> lines;
    while (std::getline(f, l)) {
      if (!l.empty() && l.back() == '\r') l.pop_back();
      if (!l.empty() && l[0] == '#') continue;
      lines.push_back(l);
    }
    while (!lines.empty() && lines.back().empty()) lines.pop_back();
    for (size_t k = 0; k < lines.size(); k += 2) {
      if (lines[k].empty()) { --k; continue; }
      std::istringstream s(lines[k]);
      ColmapImage im;
      if (!(s >> im.id >> im.qvec[0] >> im.qvec[1] >> im.qvec[2] >> im.qvec[3] >> im.tvec[0] >> im.tvec[1] >> im.tvec[2] >> im.camera_id >> im.name)) bad("images.txt", k);
      if (k + 1 < lines.size()) {
        std::istringstream ps(lines[k + 1]);
        ColmapPoint2D p;
        while (ps >> p.x) {
          if (!(ps >> p.y >> p.point3d_id)) bad("images.txt", k + 1);
          im.points2d.push_back(p);
        }
      }
      m.images[im.id] = std::move(im);
    }
  }
  const auto pl = DataLines(dir + "/points3D.txt");
  for (size_t k = 0; k < pl.size(); ++k) {
    std::istringstream s(pl[k]);
    ColmapPoint3D p;
    int r, g, b;
    if (!(s >> p.id >> p.xyz[0] >> p.xyz[1] >> p.xyz[2] >> r >> g >> b >> p.error)) bad("points3D.txt", k);
    p.rgb = {uint8_t(r), uint8_t(g), uint8_t(b)};
    ColmapTrackElement t;
    while (s >> t.image_id) {
      if (!(s >> t.point2d_idx)) bad("points3D.txt", k);
      p.track.push_back(t);
    }
    m.points[p.id] = std::move(p);
  }
  ValidateColmapModel(m, dir);
  return m;
}

ColmapPinhole ColmapPinholeOf(const ColmapCamera& c) {
  const bool one_focal = c.model == "SIMPLE_PINHOLE" || c.model == "SIMPLE_RADIAL" || c.model == "RADIAL";
  if (one_focal) return {c.params[0], c.params[0], c.params[1], c.params[2]};
  return {c.params[0], c.params[1], c.params[2], c.params[3]};
}

Intrinsics IntrinsicsOfColmapCamera(const ColmapCamera& c) {
  Intrinsics in;
  in.width = int(c.width);
  in.height = int(c.height);
  const ColmapPinhole k = ColmapPinholeOf(c);
  in.fx = k.fx;
  in.fy = k.fy;
  // COLMAP's principal point is in its pixel convention (pixel centres at +0.5).
  in.cx = k.cx - 0.5;
  in.cy = k.cy - 0.5;
  if (c.model == "SIMPLE_RADIAL") {
    in.distortion = DistortionModel::kSimpleRadial;
    in.distortion_params = {c.params[3]};
  } else if (c.model == "RADIAL") {
    in.distortion = DistortionModel::kRadial;
    in.distortion_params = {c.params[3], c.params[4]};
  } else if (c.model == "OPENCV") {
    in.distortion = DistortionModel::kOpenCV;
    in.distortion_params = {c.params[4], c.params[5], c.params[6], c.params[7]};
  }
  return in;
}

std::vector<double> ColmapParamsOf(const std::string& model, const Intrinsics& k) {
  const double cx = k.cx + 0.5, cy = k.cy + 0.5, f = 0.5 * (k.fx + k.fy);
  const LensCoefficients l = k.Lens();
  DistortionModel m;
  try {
    m = DistortionModelFromColmapName(model);
  } catch (const std::invalid_argument&) {
    Fail("--camera-model", "unknown COLMAP camera model '" + model + "'", "use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
  }
  for (int i = LensParameterCount(m); i < 4; ++i)
    if (l[i] != 0)
      Fail("--camera-model", "COLMAP's " + model + " cannot hold these cameras' lens distortion", "use --camera-model " + ColmapModelNameOf(k) + " (or leave it out)");
  if (model == "SIMPLE_PINHOLE") return {f, cx, cy};
  if (model == "PINHOLE") return {k.fx, k.fy, cx, cy};
  if (model == "SIMPLE_RADIAL") return {f, cx, cy, l[0]};
  if (model == "RADIAL") return {f, cx, cy, l[0], l[1]};
  return {k.fx, k.fy, cx, cy, l[0], l[1], l[2], l[3]};
}

std::string ColmapModelNameOf(const Intrinsics& k) {
  const LensCoefficients l = k.Lens();
  if (l[2] != 0 || l[3] != 0) return "OPENCV";
  if (l[1] != 0) return "RADIAL";
  if (l[0] != 0) return "SIMPLE_RADIAL";
  return "PINHOLE";
}

ColmapModel ReadColmapModel(const std::string& dir) {
  if (fs::exists(dir + "/cameras.bin")) return ReadColmapBinary(dir);
  if (fs::exists(dir + "/cameras.txt")) return ReadColmapText(dir);
  Fail(dir, "holds neither cameras.bin nor cameras.txt", "give a COLMAP sparse model folder (e.g. sparse/0)");
}

double ColmapMeanReprojectionError(const ColmapModel& m) {
  double sum = 0;
  size_t n = 0;
  for (const auto& [id, p] : m.points)
    for (const auto& t : p.track) {
      const auto& im = m.images.at(t.image_id);
      const Intrinsics k = IntrinsicsOfColmapCamera(m.cameras.at(im.camera_id));
      const Eigen::Quaterniond q(im.qvec[0], im.qvec[1], im.qvec[2], im.qvec[3]);
      const Eigen::Vector3d x = q * Eigen::Vector3d(p.xyz[0], p.xyz[1], p.xyz[2]) + Eigen::Vector3d(im.tvec[0], im.tvec[1], im.tvec[2]);
      const Eigen::Vector2d px = k.ProjectWithLens(x) + Eigen::Vector2d(0.5, 0.5);  // back to COLMAP's pixel centres
      const auto& o = im.points2d[t.point2d_idx];
      sum += std::hypot(px.x() - o.x, px.y() - o.y);
      ++n;
    }
  return n ? sum / n : 0.0;
}

}  // namespace dage
