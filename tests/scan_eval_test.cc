// Known-answer tests of the scan protocols (Tanks and Temples, DTU, ETH3D-style), the alignment
// to a scan, and the files they read.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <random>

#include "base/error.h"
#include "export/ply_io.h"
#include "stages/eval/dtu_mask.h"
#include "stages/eval/scan_alignment.h"
#include "stages/eval/scan_eval.h"
#include "stages/eval/scan_io.h"
#include "stages/eval/scan_protocols.h"
#include "stages/eval/svg_plot.h"
#include "test_util.h"

namespace dage {
namespace {

// A grid of n x n points at cell centres of spacing h on z = 0: voxel down-sampling at h leaves
// it unchanged, so the protocol's distances can be computed independently.
PointCloud Grid(int n, double h) {
  PointCloud c;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) c.points.emplace_back(float((i + 0.5) * h), float((j + 0.5) * h), 0.f);
  return c;
}

// Brute-force nearest distances (no kd-tree): the independent reference.
std::vector<double> BruteDistances(const std::vector<Eigen::Vector3f>& from, const std::vector<Eigen::Vector3f>& to) {
  std::vector<double> d(from.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < long(from.size()); ++i) {
    double best = 1e300;
    for (const auto& q : to) best = std::min(best, double((from[i] - q).squaredNorm()));
    d[i] = std::sqrt(best);
  }
  return d;
}

double Share(const std::vector<double>& d, double t) {
  size_t n = 0;
  for (double x : d) n += x < t;
  return double(n) / d.size();
}

TEST(ScanProtocols, ScanAgainstItselfIsPerfect) {
  const PointCloud scan = Grid(60, 0.5);
  const auto tnt = ScoreTanksAndTemples(scan, scan, nullptr, 1.0);
  EXPECT_DOUBLE_EQ(tnt.precision, 1.0);
  EXPECT_DOUBLE_EQ(tnt.recall, 1.0);
  EXPECT_DOUBLE_EQ(tnt.fscore, 1.0);
  for (float d : tnt.recon_distance) EXPECT_EQ(d, 0.f);
  const auto dtu = ScoreDtu(scan, scan, nullptr, nullptr, 0.2, 20);
  EXPECT_EQ(dtu.accuracy, 0.0);
  EXPECT_EQ(dtu.completeness, 0.0);
  for (const auto& e : ScoreEth3d(tnt.recon_distance, tnt.scan_distance, {0.01, 0.1, 1})) {
    EXPECT_DOUBLE_EQ(e.accuracy, 1.0);
    EXPECT_DOUBLE_EQ(e.completeness, 1.0);
  }
}

TEST(ScanProtocols, RegionRemovedAndNoiseMatchIndependentValues) {
  const double h = 0.5, tau = 1.0, sigma = 0.5;
  const PointCloud scan = Grid(100, h);
  // Reconstruction: the scan without a disc of radius 10 and with Gaussian noise along the normal.
  PointCloud recon;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, sigma);
  std::vector<double> dz;
  for (const auto& p : scan.points) {
    if ((p.head<2>() - Eigen::Vector2f(25, 25)).norm() < 10) continue;
    const double z = noise(rng);
    recon.points.emplace_back(p.x(), p.y(), float(z));
    dz.push_back(std::abs(z));
  }
  const auto tnt = ScoreTanksAndTemples(recon, scan, nullptr, tau);
  ASSERT_EQ(tnt.recon.size(), recon.size());  // down-sampling at tau / 2 keeps every point here
  ASSERT_EQ(tnt.scan.size(), scan.size());
  const std::vector<double> r2s = BruteDistances(recon.points, scan.points), s2r = BruteDistances(scan.points, recon.points);
  // Independent values within 1 %.
  EXPECT_NEAR(tnt.precision, Share(r2s, tau), 0.01 * Share(r2s, tau));
  EXPECT_NEAR(tnt.recall, Share(s2r, tau), 0.01 * Share(s2r, tau));
  // Closed form: a point straight above its grid node has |dz| to the scan, so precision is
  // P(|N(0, sigma)| < tau) = erf(tau / (sigma sqrt 2)); recall misses the disc's area.
  EXPECT_NEAR(tnt.precision, std::erf(tau / (sigma * std::sqrt(2.0))), 0.01);
  const double disc_share = M_PI * 100 / (50.0 * 50.0);
  EXPECT_LT(tnt.recall, 1 - disc_share + 0.02);
  EXPECT_GT(tnt.recall, 1 - disc_share - 0.02);
  EXPECT_NEAR(tnt.fscore, 2 * tnt.precision * tnt.recall / (tnt.precision + tnt.recall), 1e-12);
  // DTU: mean distances under the cut-off; accuracy closed form sigma sqrt(2 / pi).
  const double cut = 20;
  const auto dtu = ScoreDtu(recon, scan, nullptr, nullptr, 0.2, cut);
  double sa = 0, sc = 0;
  size_t na = 0, nc = 0;
  for (double d : r2s) if (d < cut) { sa += d; ++na; }
  for (double d : s2r) if (d < cut) { sc += d; ++nc; }
  EXPECT_NEAR(dtu.accuracy, sa / na, 0.01 * sa / na);
  EXPECT_NEAR(dtu.completeness, sc / nc, 0.01 * sc / nc);
  EXPECT_NEAR(dtu.accuracy, sigma * std::sqrt(2 / M_PI), 0.02 * sigma);
  EXPECT_NEAR(dtu.overall, 0.5 * (dtu.accuracy + dtu.completeness), 1e-12);
  // ETH3D-style at three tolerances.
  for (const auto& e : ScoreEth3d(tnt.recon_distance, tnt.scan_distance, {0.25, 0.5, 1.0})) {
    EXPECT_NEAR(e.accuracy, Share(r2s, e.tolerance), 0.01 * Share(r2s, e.tolerance)) << e.tolerance;
    EXPECT_NEAR(e.completeness, Share(s2r, e.tolerance), 0.01 * Share(s2r, e.tolerance)) << e.tolerance;
  }
  // The curve is cumulative and reaches precision at tau.
  for (size_t k = 1; k < tnt.curve_precision.size(); ++k) EXPECT_GE(tnt.curve_precision[k], tnt.curve_precision[k - 1]);
}

TEST(ScanProtocols, DtuMaskAndPlaneSelectPoints) {
  test::TempDir tmp("dtu_mask");
  const PointCloud scan = Grid(40, 1.0);  // x, y in [0.5, 39.5]
  PointCloud recon = scan;
  for (auto& p : recon.points) p.z() = p.x() < 20 ? 1.0f : 5.0f;  // the right half farther off
  DtuObservationMask m;
  m.bb_min = Eigen::Vector3d(0, 0, -10);
  m.resolution = 1;
  m.dims[0] = 41; m.dims[1] = 41; m.dims[2] = 21;
  m.observed.assign(41 * 41 * 21, 0);
  for (int z = 0; z < 21; ++z)
    for (int y = 0; y < 41; ++y)
      for (int x = 0; x < 20; ++x) m.observed[x + 41 * (y + 41 * z)] = 1;  // only the left half observed
  WriteDtuObservationMask(tmp / "ObsMask.mat", m);
  WriteDtuPlane(tmp / "Plane.mat", Eigen::Vector4d(-1, 0, 0, 20));  // x < 20 is "above"
  const DtuObservationMask back = ReadDtuObservationMask(tmp / "ObsMask.mat");
  ASSERT_EQ(back.dims[0], 41);
  EXPECT_TRUE(back.Observed(Eigen::Vector3f(3, 7, 1)));
  EXPECT_FALSE(back.Observed(Eigen::Vector3f(25, 7, 1)));
  EXPECT_FALSE(back.Observed(Eigen::Vector3f(-5, 7, 1)));
  const Eigen::Vector4d plane = ReadDtuPlane(tmp / "Plane.mat");
  const auto dtu = ScoreDtu(recon, scan, &back, &plane, 0.2, 20);
  // Points at x = 19.5 round to voxel 20, which is unobserved: the left half is x <= 18.5.
  EXPECT_NEAR(dtu.accuracy, 1.0, 1e-6);
  EXPECT_NEAR(dtu.completeness, 1.0, 1e-6);
  EXPECT_EQ(dtu.recon_points_scored, size_t(19 * 40));
  EXPECT_EQ(dtu.scan_points_scored, size_t(20 * 40));
  EXPECT_THROW(ReadDtuObservationMask(tmp / "Plane.mat"), Error);
}

TEST(ScanProtocols, ThinningKeepsSpacing) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0, 10);
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i < 20000; ++i) p.emplace_back(u(rng), u(rng), 0.f);
  const auto kept = ThinToSpacing(p, 0.2);
  ASSERT_GT(kept.size(), 100u);
  const auto self = BruteDistances(std::vector<Eigen::Vector3f>(kept.begin(), kept.begin() + 200), kept);
  // Every kept point is at least the spacing from every other kept point...
  for (size_t i = 0; i < 200; ++i) {
    double best = 1e300;
    for (size_t j = 0; j < kept.size(); ++j)
      if (j != i) best = std::min(best, double((kept[i] - kept[j]).norm()));
    EXPECT_GE(best, 0.2 - 1e-6);
  }
  (void)self;
  // ...and every input point has a kept point within it.
  const auto cover = BruteDistances(std::vector<Eigen::Vector3f>(p.begin(), p.begin() + 2000), kept);
  for (double d : cover) EXPECT_LE(d, 0.2 + 1e-6);
}

// An asymmetric surface (a tilted, wavy height field with a bump), so the alignment is unique.
PointCloud Surface(int n) {
  PointCloud c;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 10);
  for (int i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    const double z = std::sin(x) * std::cos(1.3 * y) + 0.3 * x + 2 * std::exp(-((x - 7) * (x - 7) + (y - 3) * (y - 3)));
    c.points.emplace_back(float(x), float(y), float(z));
  }
  return c;
}

TEST(ScanAlignment, RecoversAKnownSimilarity) {
  const PointCloud scan = Surface(60000);
  Sim3 truth;  // reconstruction -> scan
  truth.s = 1.7;
  truth.R = Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  truth.t = Eigen::Vector3d(0.4, -2.0, 1.1);
  // Reconstruction: a different sample of the surface with noise, in its own frame.
  PointCloud recon = Surface(40000);
  std::mt19937 rng(2);
  std::normal_distribution<float> noise(0, 0.01f);
  for (auto& p : recon.points) p += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
  recon = Transformed(recon, truth.Inverse());
  // Initial guess as camera centres would give it: 2 degrees, 3 % scale and 0.2 units off.
  Sim3 init = truth;
  init.R = Eigen::AngleAxisd(2 * M_PI / 180, Eigen::Vector3d(0, 1, 0)).toRotationMatrix() * truth.R;
  init.s *= 1.03;
  init.t += Eigen::Vector3d(0.2, 0.1, -0.1);
  ScanAlignmentOptions opt;
  opt.tau = 0.05;
  std::vector<IcpStageReport> stages;
  const Sim3 got = RefineAlignmentToScan(recon, scan, init, nullptr, opt, &stages);
  ASSERT_EQ(stages.size(), 3u);
  const double rot_deg = Eigen::AngleAxisd(got.R * truth.R.transpose()).angle() * 180 / M_PI;
  EXPECT_LT(rot_deg, 0.05);
  EXPECT_LT(std::abs(got.s / truth.s - 1), 0.001);
  EXPECT_LT((got.t - truth.t).norm(), 0.01);
  EXPECT_GT(stages.back().inlier_share, 0.9);
}

TEST(ScanAlignment, ClutterOutsideTheScanDoesNotDragAGoodAlignment) {
  // The scan holds a wavy patch; the reconstruction also holds a table beside it that the scan
  // does not, and starts exactly aligned (known cameras). ICP pairs the table with the patch's
  // edge and drifts; the outcome must not be worse than the start.
  PointCloud scan, recon;
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(0, 1);
  for (int i = 0; i < 30000; ++i) {
    const float x = u(rng), y = u(rng);
    const Eigen::Vector3f p(x, y, 0.05f * std::sin(6 * x) * std::cos(5 * y));
    scan.points.push_back(p);
    if (i % 2) recon.points.push_back(p);
  }
  for (int i = 0; i < 60000; ++i) recon.points.emplace_back(1.02f + 2 * u(rng), u(rng), 0.08f + 0.3f * u(rng) * u(rng));
  ScanAlignmentOptions opt;
  opt.tau = 0.005;
  ScanAlignmentOutcome outcome;
  const Sim3 got = RefineAlignmentToScan(recon, scan, Sim3(), nullptr, opt, nullptr, &outcome);
  EXPECT_LT(got.t.norm(), opt.tau);
  EXPECT_LT(std::abs(got.s - 1), 0.002);
  EXPECT_LT(Eigen::AngleAxisd(got.R).angle() * 180 / M_PI, 0.2);
}

TEST(ScanIo, StlBinaryAndAsciiAndAreaSampling) {
  test::TempDir tmp("stl");
  // Two triangles: one of area 2, one of area 0.5 (and a degenerate one).
  const float tris[3][9] = {{0, 0, 0, 2, 0, 0, 0, 2, 0}, {0, 0, 5, 1, 0, 5, 0, 1, 5}, {0, 0, 0, 1, 1, 1, 2, 2, 2}};
  {
    std::ofstream f(tmp / "m.stl", std::ios::binary);
    char header[80] = {0};
    f.write(header, 80);
    uint32_t n = 3;
    f.write(reinterpret_cast<char*>(&n), 4);
    for (const auto& t : tris) {
      float nrm[3] = {0, 0, 1};
      f.write(reinterpret_cast<char*>(nrm), 12);
      f.write(reinterpret_cast<const char*>(t), 36);
      uint16_t attr = 0;
      f.write(reinterpret_cast<char*>(&attr), 2);
    }
  }
  {
    std::ofstream f(tmp / "a.stl");
    f << "solid x\n";
    for (const auto& t : tris) {
      f << "facet normal 0 0 1\nouter loop\n";
      for (int v = 0; v < 3; ++v) f << "vertex " << t[3 * v] << " " << t[3 * v + 1] << " " << t[3 * v + 2] << "\n";
      f << "endloop\nendfacet\n";
    }
    f << "endsolid x\n";
  }
  for (const char* name : {"m.stl", "a.stl"}) {
    const TriangleMesh m = ReadStl(tmp / name);
    ASSERT_EQ(m.faces.size(), 3u) << name;
    const PointCloud c = LoadScanPoints(tmp / name, 50000);
    ASSERT_EQ(c.size(), 50000u);
    size_t top = 0;
    for (const auto& p : c.points) top += p.z() > 4;
    EXPECT_NEAR(double(top) / c.size(), 0.5 / 2.5, 0.01) << name;  // samples follow area
  }
  std::ofstream(tmp / "bad.stl") << "not an stl";
  EXPECT_THROW(LoadScanPoints(tmp / "bad.stl", 10), Error);
  EXPECT_THROW(LoadScanPoints(tmp / "missing.ply", 10), Error);
}

TEST(ScanIo, TransformAndCropFiles) {
  test::TempDir tmp("xf");
  std::ofstream(tmp / "t.txt") << "0 -2 0 1\n2 0 0 2\n0 0 2 3\n0 0 0 1\n";
  const Sim3 T = ReadTransformFile(tmp / "t.txt");
  EXPECT_NEAR(T.s, 2.0, 1e-12);
  EXPECT_NEAR((T(Eigen::Vector3d(1, 0, 0)) - Eigen::Vector3d(1, 4, 3)).norm(), 0, 1e-12);
  std::ofstream(tmp / "shear.txt") << "1 1 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  EXPECT_THROW(ReadTransformFile(tmp / "shear.txt"), Error);
  std::ofstream(tmp / "crop.json") << R"({"axis_max": 1.0, "axis_min": -1.0, "bounding_polygon": [[0,0,0],[4,0,0],[4,0,4],[0,0,4]],
      "class_name": "SelectionPolygonVolume", "orthogonal_axis": "Y", "version_major": 1, "version_minor": 0})";
  const CropVolume v = ReadCropVolume(tmp / "crop.json");
  EXPECT_TRUE(v.Contains(Eigen::Vector3f(1, 0.5, 1)));
  EXPECT_FALSE(v.Contains(Eigen::Vector3f(1, 1.5, 1)));
  EXPECT_FALSE(v.Contains(Eigen::Vector3f(5, 0, 1)));
  std::ofstream(tmp / "bad.json") << R"({"axis_max": 1.0})";
  EXPECT_THROW(ReadCropVolume(tmp / "bad.json"), Error);
}

TEST(ScanEval, ErrorCloudsAndSummaryNameTheirProtocol) {
  test::TempDir tmp("scan_eval");
  PointCloud scan = Grid(80, 0.5);
  WritePly(tmp / "scan.ply", scan);
  PointCloud recon = scan;
  for (auto& p : recon.points) p.z() += 0.3f;
  EvalOptions opt;
  opt.gt_scan = tmp / "scan.ply";
  opt.tnt_tau = "1,0.5,0.2";
  opt.tolerances = "0.1,0.5";
  opt.protocols = "tnt,dtu,eth3d";
  opt.scan_icp = false;
  opt.units = "mm";
  const ScanEvalResult r = EvaluateAgainstScan(recon, Sim3(), "identity", opt, tmp.path());
  ASSERT_EQ(r.summary["tanks_and_temples"].size(), 3u);
  EXPECT_DOUBLE_EQ(r.summary["tanks_and_temples"][0]["tau"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(r.summary["tanks_and_temples"][0]["fscore"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(r.summary["tanks_and_temples"][2]["fscore"].get<double>(), 0.0);  // 0.3 > 0.2
  EXPECT_NEAR(r.summary["dtu"]["accuracy"].get<double>(), 0.3, 1e-5);
  EXPECT_EQ(r.summary["eth3d"].size(), 2u);
  EXPECT_EQ(r.summary["units"], "mm");
  for (const auto& t : r.summary["tanks_and_temples"]) EXPECT_TRUE(t.contains("protocol"));
  const PointCloud err = ReadPlyCloud(tmp / "recon_error.ply");
  EXPECT_EQ(err.size(), recon.size());
  EXPECT_TRUE(err.HasColors());
  ASSERT_EQ(err.confidence.size(), 0u);  // the scalar is "distance", not a confidence
  std::ifstream f(tmp / "recon_error.ply");
  std::string header((std::istreambuf_iterator<char>(f)), {});
  EXPECT_NE(header.find("property float distance"), std::string::npos);
  opt.tolerances = "0.1,x";
  EXPECT_THROW(EvaluateAgainstScan(recon, Sim3(), "identity", opt, tmp.path()), Error);
}

TEST(SvgPlot, NumbersAndTicks) {
  EXPECT_EQ(FormatNumber(0.0012345), "0.00123");
  EXPECT_EQ(FormatNumber(12.3456), "12.3");
  EXPECT_EQ(FormatNumber(1500000), "1.5e+06");
  EXPECT_EQ(FormatNumber(2.0), "2");
  const auto t = NiceTicks(0.13, 0.97, 5);
  ASSERT_FALSE(t.empty());
  EXPECT_NEAR(t.front(), 0.2, 1e-12);
  EXPECT_NEAR(t[1] - t[0], 0.2, 1e-12);
  const std::string svg = LinePlot(MakeSpec("t", "x (mm)", "y (mm)"), {PlotSeries{"a", {0, 1, 2}, {0, 1, 4}, "#000", true, "", ""}});
  EXPECT_NE(svg.find("class='axis-label'"), std::string::npos);
  EXPECT_NE(svg.find("class='tick'"), std::string::npos);
  EXPECT_NE(svg.find("class='legend'"), std::string::npos);
}

}  // namespace
}  // namespace dage
