#include "datasets/synthetic_scene.h"

#include <omp.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "base/atomic_file.h"
#include "base/error.h"
#include "scene/json_utils.h"
#include "export/npy_io.h"
#include "export/ply_io.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Uniform double in [0, 1) from mt19937 words: std distributions differ across standard
// libraries, this does not, so scenes are bit-identical everywhere for a seed.
struct Rng {
  std::mt19937 gen;
  explicit Rng(uint32_t seed) : gen(seed) {}
  double Uniform() { return (gen() >> 5) * (1.0 / 134217728.0); }
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  double Normal() {
    double u1 = std::max(Uniform(), 1e-12), u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * M_PI * u2);
  }
};

inline uint32_t Hash(int x, int y, int z, int salt) {
  uint32_t h = uint32_t(x) * 73856093u ^ uint32_t(y) * 19349663u ^ uint32_t(z) * 83492791u ^ uint32_t(salt) * 2654435761u;
  h ^= h >> 13; h *= 0x5bd1e995u; h ^= h >> 15;
  return h;
}
inline double Lattice(int x, int y, int z, int salt) { return (Hash(x, y, z, salt) & 0xffffff) / double(0xffffff); }

double ValueNoise(const Eigen::Vector3d& p, int salt) {
  const double fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
  const int ix = int(fx), iy = int(fy), iz = int(fz);
  auto s = [](double t) { return t * t * (3 - 2 * t); };
  const double tx = s(p.x() - fx), ty = s(p.y() - fy), tz = s(p.z() - fz);
  double v = 0;
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
        v += w * Lattice(ix + dx, iy + dy, iz + dz, salt);
      }
  return v;
}

// Solid texture: multi-octave value noise (3 to 50 cycles per metre) modulating a per-texture
// palette, with a hard-edged cell layer so SIFT finds corners at several scales.
// strength < 1 pulls the luminance and hue modulation towards their means (weaker texture).
Eigen::Vector3d Texture(const Eigen::Vector3d& p, int tex, double strength) {
  static const double palette[8][3] = {{0.85, 0.55, 0.35}, {0.35, 0.6, 0.85}, {0.55, 0.8, 0.4}, {0.85, 0.8, 0.45},
                                       {0.75, 0.45, 0.75}, {0.5, 0.75, 0.75}, {0.9, 0.6, 0.6}, {0.6, 0.6, 0.9}};
  double n = 0, amp = 0.5, freq = 3.0;
  for (int o = 0; o < 5; ++o) {
    n += amp * ValueNoise(p * freq, tex * 17 + o);
    amp *= 0.6;
    freq *= 2.1;
  }
  n /= 1.17;
  const double cell = Lattice(int(std::floor(p.x() * 9)), int(std::floor(p.y() * 9)), int(std::floor(p.z() * 9)), tex + 101);
  double hue = ValueNoise(p * 1.7, tex + 55);
  if (strength != 1.0) hue = 0.5 + strength * (hue - 0.5);
  const double* a = palette[tex % 8];
  const double* b = palette[(tex + 3) % 8];
  Eigen::Vector3d base(a[0] * (1 - hue) + b[0] * hue, a[1] * (1 - hue) + b[1] * hue, a[2] * (1 - hue) + b[2] * hue);
  double l = std::clamp(0.15 + 1.1 * n * (0.6 + 0.5 * cell), 0.0, 1.3);
  if (strength != 1.0) l = 0.65 + strength * (l - 0.65);  // (exactly the old texture at 1)
  return base * l;
}

double IntersectSphere(const Primitive& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Eigen::Vector3d* n) {
  const double r = s.half.x();
  const Eigen::Vector3d oc = o - s.centre;
  const double b = oc.dot(d), c = oc.squaredNorm() - r * r;
  const double disc = b * b - c;
  if (disc < 0) return kInf;
  const double sq = std::sqrt(disc);
  double t = -b - sq;
  if (t <= 1e-9) t = -b + sq;
  if (t <= 1e-9) return kInf;
  *n = (o + t * d - s.centre) / r;
  return t;
}

double IntersectBox(const Primitive& bx, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Eigen::Vector3d* n) {
  const double c = std::cos(bx.yaw), s = std::sin(bx.yaw);
  Eigen::Matrix3d Ry;  // box-to-world rotation about y
  Ry << c, 0, s, 0, 1, 0, -s, 0, c;
  const Eigen::Vector3d lo = Ry.transpose() * (o - bx.centre), ld = Ry.transpose() * d;
  double tn = -kInf, tf = kInf;
  int an = -1, af = -1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(ld[k]) < 1e-15) {
      if (std::abs(lo[k]) > bx.half[k]) return kInf;
      continue;
    }
    double t1 = (-bx.half[k] - lo[k]) / ld[k], t2 = (bx.half[k] - lo[k]) / ld[k];
    if (t1 > t2) std::swap(t1, t2);
    if (t1 > tn) { tn = t1; an = k; }
    if (t2 < tf) { tf = t2; af = k; }
  }
  if (tn > tf) return kInf;
  double t;
  int axis;
  if (!bx.inside) {
    if (tn <= 1e-9) return kInf;
    t = tn; axis = an;
  } else {
    if (tf <= 1e-9) return kInf;
    t = tf; axis = af;
  }
  Eigen::Vector3d ln = Eigen::Vector3d::Zero();
  const Eigen::Vector3d hit = lo + t * ld;
  ln[axis] = hit[axis] > 0 ? 1.0 : -1.0;
  if (bx.inside) ln = -ln;
  *n = Ry * ln;
  return t;
}

Pose LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d down(0, 1, 0);
  const Eigen::Vector3d z = (target - centre).normalized();
  const Eigen::Vector3d x = down.cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Pose p;
  p.R.col(0) = x; p.R.col(1) = y; p.R.col(2) = z;
  p.t = centre;
  return p;
}

Eigen::Matrix3d SmallRotation(Rng& rng, double sigma_rad) {
  Eigen::Vector3d w(rng.Normal(), rng.Normal(), rng.Normal());
  w *= sigma_rad;
  if (w.norm() < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
}

void AddBoxMesh(const Primitive& b, TriangleMesh& m) {
  const double c = std::cos(b.yaw), s = std::sin(b.yaw);
  Eigen::Matrix3d Ry;
  Ry << c, 0, s, 0, 1, 0, -s, 0, c;
  const int base = int(m.vertices.size());
  for (int i = 0; i < 8; ++i) {
    Eigen::Vector3d l((i & 1 ? 1 : -1) * b.half.x(), (i & 2 ? 1 : -1) * b.half.y(), (i & 4 ? 1 : -1) * b.half.z());
    m.vertices.push_back((Ry * l + b.centre).cast<float>());
  }
  const int quads[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
  for (const auto& q : quads) {
    m.faces.push_back({base + q[0], base + q[1], base + q[2]});
    m.faces.push_back({base + q[0], base + q[2], base + q[3]});
  }
}

void AddSphereMesh(const Primitive& sp, TriangleMesh& m, int slices = 96, int stacks = 48) {
  const int base = int(m.vertices.size());
  const double r = sp.half.x();
  for (int i = 0; i <= stacks; ++i) {
    const double th = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      Eigen::Vector3d p(r * std::sin(th) * std::cos(ph), r * std::cos(th), r * std::sin(th) * std::sin(ph));
      m.vertices.push_back((p + sp.centre).cast<float>());
    }
  }
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      const int a = base + i * slices + j, b = base + i * slices + (j + 1) % slices;
      const int c = a + slices, d = b + slices;
      if (i > 0) m.faces.push_back({a, b, c});
      if (i + 1 < stacks) m.faces.push_back({b, d, c});
    }
}

}  // namespace

double CastRay(const std::vector<Primitive>& prims, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Eigen::Vector3d* normal,
               int* hit_index) {
  double best = kInf;
  for (size_t i = 0; i < prims.size(); ++i) {
    Eigen::Vector3d n;
    const double t = prims[i].kind == Primitive::kSphere ? IntersectSphere(prims[i], o, d, &n) : IntersectBox(prims[i], o, d, &n);
    if (t < best) {
      best = t;
      if (normal) *normal = n;
      if (hit_index) *hit_index = int(i);
    }
  }
  return best;
}

double SyntheticScene::Extent() const {
  for (const auto& p : primitives)
    if (p.inside) return 2.0 * p.half.norm();
  return 1.0;
}

Trajectory ParseTrajectory(const std::string& s) {
  if (s == "orbit") return Trajectory::kOrbit;
  if (s == "forward") return Trajectory::kForward;
  if (s == "handheld") return Trajectory::kHandheld;
  if (s == "rotation") return Trajectory::kRotation;
  if (s == "loop") return Trajectory::kLoop;
  if (s == "figure-eight") return Trajectory::kFigureEight;
  Fail("--trajectory", "unknown trajectory '" + s + "'", "use orbit, forward, handheld, rotation, loop or figure-eight");
}

SyntheticScene GenerateSyntheticScene(const SyntheticOptions& opt) {
  if (opt.num_frames < 1 || opt.width < 8 || opt.height < 8) Fail("synthetic", "needs at least 1 frame of 8x8 pixels", "raise --frames/--width/--height");
  SyntheticScene sc;
  sc.options = opt;
  Rng rng(opt.seed);
  Primitive room;
  room.kind = Primitive::kBox;
  room.centre = {0, -0.3, 0};
  room.half = {3.5, 1.5, 3.5};
  room.inside = true;
  // Textures depend on the seed, so two seeds give scenes that share no appearance.
  const int tex_base = int(opt.seed % 100000) * 13;
  room.texture = tex_base;
  sc.primitives.push_back(room);
  const double floor_y = room.centre.y() + room.half.y();
  std::vector<std::pair<Eigen::Vector2d, double>> placed;
  for (int k = 0, tries = 0; k < opt.num_objects && tries < 1000; ++tries) {
    const bool sphere = (k % 3) == 2;
    const double size = rng.Uniform(0.18, 0.38);
    const double ang = rng.Uniform(0, 2 * M_PI), rad = rng.Uniform(0.0, 1.1);
    Eigen::Vector2d c(rad * std::cos(ang), rad * std::sin(ang));
    bool ok = true;
    for (const auto& q : placed) ok &= (q.first - c).norm() > q.second + size * 1.5 + 0.05;
    if (!ok) continue;
    Primitive p;
    p.texture = tex_base + 1 + k;
    if (sphere) {
      p.kind = Primitive::kSphere;
      p.half = Eigen::Vector3d::Constant(size);
      p.centre = {c.x(), floor_y - size, c.y()};
    } else {
      p.kind = Primitive::kBox;
      const double h = rng.Uniform(0.15, 0.45);
      p.half = {size, h, size * rng.Uniform(0.6, 1.0)};
      p.yaw = rng.Uniform(0, M_PI);
      p.centre = {c.x(), floor_y - h, c.y()};
    }
    placed.push_back({c, size * 1.5});
    sc.primitives.push_back(p);
    ++k;
  }
  if (opt.occluding_wall) {
    Primitive w;
    w.kind = Primitive::kBox;
    w.centre = {0.0, floor_y - 0.6, -1.45};
    w.half = {0.35, 0.6, 0.03};
    w.texture = tex_base + 7;
    sc.primitives.push_back(w);
  }

  sc.intrinsics = Intrinsics::FromFocal(opt.width, opt.height, opt.focal);
  sc.intrinsics.distortion = opt.distortion;
  sc.intrinsics.distortion_params = opt.distortion_params;
  Intrinsics second = Intrinsics::FromFocal(opt.second_width, opt.second_height, opt.second_focal);
  second.distortion = opt.distortion;
  second.distortion_params = opt.second_distortion_params;
  for (const Intrinsics* in : {&sc.intrinsics, &second})
    if ((in == &sc.intrinsics || opt.second_camera_every > 0) && int(in->distortion_params.size()) != LensParameterCount(in->distortion))
      Fail("synthetic scene", "the lens model takes " + std::to_string(LensParameterCount(in->distortion)) + " coefficients, got " +
                                  std::to_string(in->distortion_params.size()), "give k1 | k1 k2 | k1 k2 p1 p2");
  for (int i = 0; i < opt.num_frames; ++i)
    sc.frame_intrinsics.push_back(opt.second_camera_every > 0 && i % opt.second_camera_every == opt.second_camera_every - 1 ? second : sc.intrinsics);
  const Eigen::Vector3d target(0, 0.55, 0);
  for (int i = 0; i < opt.num_frames; ++i) {
    const double s = opt.num_frames > 1 ? double(i) / (opt.num_frames - 1) : 0.0;
    Pose p;
    if (opt.trajectory == Trajectory::kRotation) {
      const double th = (-30.0 + 60.0 * s) * M_PI / 180.0;
      const Eigen::Vector3d c(0, -0.35, -opt.orbit_radius);
      p = LookAt(c, c + Eigen::Vector3d(std::sin(th), 0.3, std::cos(th)));
    } else if (opt.trajectory == Trajectory::kLoop || opt.trajectory == Trajectory::kFigureEight) {
      const double th = opt.orbit_arc_deg * s * M_PI / 180.0;
      Eigen::Vector3d c, dir;
      if (opt.trajectory == Trajectory::kLoop) {
        // On the circle, looking out at the walls 35 deg ahead of the outward normal; the height
        // wanders a little so laps are not copies of each other.
        c = Eigen::Vector3d(opt.orbit_radius * std::sin(th), -0.35 + 0.06 * std::sin(0.37 * th), -opt.orbit_radius * std::cos(th));
        const double look = th + 35.0 * M_PI / 180.0;
        dir = Eigen::Vector3d(std::sin(look), 0.12, -std::cos(look));
      } else {
        // Gerono's lemniscate, looking along the way turned 40 deg towards the outside of the room.
        const double R = opt.orbit_radius;
        c = Eigen::Vector3d(R * std::sin(th), -0.35, R * std::sin(th) * std::cos(th));
        const Eigen::Vector3d tangent(std::cos(th), 0, std::cos(2 * th));
        const double yaw = std::atan2(tangent.x(), tangent.z()) + (std::sin(th) >= 0 ? 1 : -1) * 40.0 * M_PI / 180.0;
        dir = Eigen::Vector3d(std::sin(yaw), 0.12, std::cos(yaw));
      }
      p = LookAt(c, c + dir);
    } else if (opt.trajectory == Trajectory::kForward) {
      const Eigen::Vector3d c(0.3 * std::sin(3 * s), -0.25, -2.8 + 1.4 * s);
      p = LookAt(c, c + Eigen::Vector3d(0.15 * std::sin(2 * s), 0.35, 1.0));
    } else {
      const double th = (-opt.orbit_arc_deg / 2 + opt.orbit_arc_deg * s) * M_PI / 180.0;
      Eigen::Vector3d c(opt.orbit_radius * std::sin(th), -0.35, -opt.orbit_radius * std::cos(th));
      if (opt.trajectory == Trajectory::kHandheld)
        c += opt.handheld_jitter * Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal());
      p = LookAt(c, target);
      if (opt.trajectory == Trajectory::kHandheld) p.R = p.R * SmallRotation(rng, 1.0 * M_PI / 180.0);
    }
    sc.poses.push_back(p);
  }

  // Render: colour with supersampling, depth and normal at the pixel centre.
  const Eigen::Vector3d light = Eigen::Vector3d(0.4, -1.0, 0.3).normalized();
  const int ss = std::max(1, opt.supersampling);
  for (int i = 0; i < opt.num_frames; ++i) {
    const Intrinsics& K = sc.frame_intrinsics[i];
    cv::Mat img(K.height, K.width, CV_8UC3), depth(K.height, K.width, CV_32F);
    const Pose& P = sc.poses[i];
#pragma omp parallel for schedule(dynamic, 4)
    for (int v = 0; v < K.height; ++v) {
      for (int u = 0; u < K.width; ++u) {
        Eigen::Vector3d rc = K.UnprojectWithLens(u, v);
        Eigen::Vector3d dir = (P.R * rc).normalized();
        Eigen::Vector3d n;
        double t = CastRay(sc.primitives, P.t, dir, &n, nullptr);
        depth.at<float>(v, u) = std::isfinite(t) ? float(t * (P.R.transpose() * dir).z()) : 0.f;
        Eigen::Vector3d col = Eigen::Vector3d::Zero();
        for (int sy = 0; sy < ss; ++sy)
          for (int sx = 0; sx < ss; ++sx) {
            const double du = (sx + 0.5) / ss - 0.5, dv = (sy + 0.5) / ss - 0.5;
            Eigen::Vector3d d2 = (P.R * K.UnprojectWithLens(u + du, v + dv)).normalized();
            Eigen::Vector3d n2;
            int hit = -1;
            double t2 = CastRay(sc.primitives, P.t, d2, &n2, &hit);
            if (!std::isfinite(t2)) continue;
            const Eigen::Vector3d x = P.t + t2 * d2;
            const double shade = 0.6 + 0.4 * std::max(0.0, -n2.dot(light));
            col += Texture(x, sc.primitives[hit].texture, opt.texture_strength) * shade;
          }
        col /= ss * ss;
        cv::Vec3b& px = img.at<cv::Vec3b>(v, u);
        for (int k = 0; k < 3; ++k) px[k] = cv::saturate_cast<uint8_t>(255.0 * std::min(1.0, col[k]));
      }
    }
    sc.images.push_back(img);
    sc.depth.push_back(depth);
  }

  // Ground-truth mesh.
  for (const auto& p : sc.primitives) {
    if (p.kind == Primitive::kSphere) AddSphereMesh(p, sc.mesh);
    else AddBoxMesh(p, sc.mesh);
  }
  // Surface samples, area-uniform, kept only where some camera sees them (so completeness
  // measures what the frames could show).
  Rng srng(opt.seed ^ 0x9e3779b9u);
  const double spacing2 = opt.surface_sample_spacing * opt.surface_sample_spacing;
  for (const auto& f : sc.mesh.faces) {
    const Eigen::Vector3d a = sc.mesh.vertices[f[0]].cast<double>(), b = sc.mesh.vertices[f[1]].cast<double>(),
                          c = sc.mesh.vertices[f[2]].cast<double>();
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    const double area = 0.5 * cr.norm();
    if (area < 1e-12) continue;
    const double expected = area / spacing2;
    int count = int(expected);
    if (srng.Uniform() < expected - count) ++count;
    for (int k = 0; k < count; ++k) {
      double r1 = std::sqrt(srng.Uniform()), r2 = srng.Uniform();
      Eigen::Vector3d x = (1 - r1) * a + r1 * (1 - r2) * b + r1 * r2 * c;
      sc.surface.points.push_back(x.cast<float>());
      sc.surface.normals.push_back(cr.normalized().cast<float>());
    }
  }
  // Orient normals with the analytic primitive normals and test visibility.
  PointCloud visible;
  std::vector<char> keep(sc.surface.size(), 0);
  std::vector<Eigen::Vector3f> nrm(sc.surface.size());
#pragma omp parallel for schedule(dynamic, 1024)
  for (long i = 0; i < long(sc.surface.size()); ++i) {
    const Eigen::Vector3d x = sc.surface.points[i].cast<double>();
    for (size_t f = 0; f < sc.poses.size() && !keep[i]; ++f) {
      const Eigen::Vector3d xc = sc.poses[f].WorldToCamera(x);
      if (xc.z() <= 1e-6) continue;
      const Intrinsics& K = sc.frame_intrinsics[f];
      const Eigen::Vector2d uv = K.ProjectWithLens(xc);
      if (uv.x() < 0 || uv.y() < 0 || uv.x() > K.width - 1 || uv.y() > K.height - 1) continue;
      // A lens folds rays far outside its field back into the image: the pixel's own ray must be this one.
      if (K.HasDistortion() && !((K.UnprojectWithLens(uv.x(), uv.y()).normalized() - xc.normalized()).norm() < 1e-6)) continue;
      Eigen::Vector3d dir = x - sc.poses[f].t;
      const double dist = dir.norm();
      dir /= dist;
      Eigen::Vector3d n;
      const double t = CastRay(sc.primitives, sc.poses[f].t, dir, &n, nullptr);
      if (std::abs(t - dist) < 2e-3 * std::max(1.0, dist)) {
        keep[i] = 1;
        nrm[i] = n.cast<float>();
      }
    }
  }
  for (size_t i = 0; i < sc.surface.size(); ++i)
    if (keep[i]) {
      visible.points.push_back(sc.surface.points[i]);
      visible.normals.push_back(nrm[i]);
    }
  sc.surface = std::move(visible);
  return sc;
}

SyntheticOptions RoomWalk(int num_frames) {
  SyntheticOptions so;
  so.num_frames = num_frames;
  so.width = 256;
  so.height = 192;
  so.focal = 210;
  so.supersampling = 1;
  so.trajectory = Trajectory::kHandheld;
  so.orbit_arc_deg = 360;
  so.handheld_jitter = 0.15;
  so.surface_sample_spacing = 0.25;
  return so;
}

SyntheticOptions LongLoop(int num_frames, double arc_deg, Trajectory trajectory) {
  SyntheticOptions so;
  so.num_frames = num_frames;
  so.width = 128;
  so.height = 96;
  so.focal = 100;
  so.supersampling = 1;
  so.trajectory = trajectory;
  so.orbit_radius = 1.3;
  so.orbit_arc_deg = arc_deg;
  so.surface_sample_spacing = 0.25;
  return so;
}

void WriteSyntheticScene(const SyntheticScene& sc, const std::string& dir) {
  fs::create_directories(dir + "/images");
  fs::create_directories(dir + "/depth");
  nlohmann::json j;
  j["intrinsics"] = ToJson(sc.intrinsics);
  j["extent"] = sc.Extent();
  j["options"] = {{"seed", sc.options.seed}, {"num_frames", sc.options.num_frames}, {"width", sc.options.width},
                  {"height", sc.options.height}, {"focal", sc.options.focal}, {"trajectory", int(sc.options.trajectory)},
                  {"orbit_arc_deg", sc.options.orbit_arc_deg}, {"texture_strength", sc.options.texture_strength}};
  j["frames"] = nlohmann::json::array();
  for (size_t i = 0; i < sc.images.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%05zu", i);
    const std::string img = std::string("images/") + name + ".png", dep = std::string("depth/") + name + ".npy";
    cv::Mat bgr;
    cv::cvtColor(sc.images[i], bgr, cv::COLOR_RGB2BGR);
    WriteAtomically(dir + "/" + img, [&](const std::string& tmp) {
      if (!cv::imwrite(tmp, bgr, {cv::IMWRITE_PNG_COMPRESSION, 1})) Fail(tmp, "cannot write PNG", "check the folder is writable");
    });
    WriteMatNpy(dir + "/" + dep, sc.depth[i]);
    j["frames"].push_back({{"name", std::string(name) + ".png"}, {"image", img}, {"depth", dep}, {"pose_c2w", ToJson(sc.poses[i])}});
    if (i < sc.frame_intrinsics.size()) j["frames"].back()["intrinsics"] = ToJson(sc.frame_intrinsics[i]);
  }
  WritePly(dir + "/gt_mesh.ply", sc.mesh);
  WritePly(dir + "/gt_points.ply", sc.surface);
  WriteFileAtomically(dir + "/cameras.json", j.dump(1));
}

GroundTruth LoadSynthetic(const std::string& dir, bool with_depth) {
  const nlohmann::json j = ReadJsonFile(dir + "/cameras.json");
  GroundTruth gt;
  gt.source = dir;
  try {
    const Intrinsics in = IntrinsicsFromJson(j.at("intrinsics"));
    for (const auto& f : j.at("frames")) {
      gt.names.push_back(f.at("name"));
      gt.image_paths.push_back(dir + "/" + f.at("image").get<std::string>());
      gt.intrinsics.push_back(f.contains("intrinsics") ? IntrinsicsFromJson(f["intrinsics"]) : in);
      gt.poses.push_back(PoseFromJson(f.at("pose_c2w")));
      if (with_depth) gt.depth.push_back(ReadMatNpy(dir + "/" + f.at("depth").get<std::string>()));
    }
  } catch (const nlohmann::json::exception& e) {
    Fail(dir + "/cameras.json", std::string("malformed (") + e.what() + ")", "regenerate the scene with dage synth");
  }
  if (fs::exists(dir + "/gt_points.ply")) gt.surface = ReadPlyCloud(dir + "/gt_points.ply");
  if (fs::exists(dir + "/gt_mesh.ply")) gt.mesh = ReadPlyMesh(dir + "/gt_mesh.ply");
  return gt;
}

}  // namespace dage
