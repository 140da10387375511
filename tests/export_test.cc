// Export, checked with the real COLMAP binary where it matters.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>

#include <tiny_gltf.h>

#include "datasets/synthetic_scene.h"
#include "export/bundler.h"
#include "export/colmap_model.h"
#include "fusion/alignment.h"
#include "base/atomic_file.h"
#include "base/error.h"
#include "export/ply_io.h"
#include "stages/eval/metrics.h"
#include "stages/export/dense_workspace.h"
#include "stages/export/run_export.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {
bool HaveColmap() { return std::system("command -v colmap > /dev/null 2>&1") == 0; }
#define DAGE_REQUIRE_COLMAP()                                                                            \
  do {                                                                                                   \
    if (!HaveColmap()) {                                                                                 \
      std::fprintf(stderr, "\n*** SKIPPED: the colmap binary is not installed (run ./setup.sh) ***\n\n"); \
      GTEST_SKIP() << "colmap absent";                                                                   \
    }                                                                                                    \
  } while (0)

std::string RunShell(const std::string& cmd) {
  std::string out;
  std::FILE* p = ::popen(("QT_QPA_PLATFORM=offscreen " + cmd + " 2>&1").c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  ::pclose(p);
  return out;
}

double Field(const std::string& text, const std::string& name) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(name + ":\\s*([0-9.eE+-]+)"))) return -1;
  return std::stod(m[1]);
}

}  // namespace

TEST(ColmapExport, ModelAnalyzerAcceptsGroundTruthExport) {
  DAGE_REQUIRE_COLMAP();
  const auto& sc = test::CachedScene(320, 240, 10);
  const Prediction pred = test::PredictionFromScene(sc);
  ExportOptions opt;
  opt.max_points = 20000;
  const ColmapModel m = BuildColmapModel(test::FramesOf(sc), pred, opt);
  test::TempDir t("colmap");
  WriteColmapBinary(m, t / "sparse");
  const std::string out = RunShell("colmap model_analyzer --path " + (t / "sparse"));
  EXPECT_EQ(Field(out, "Registered images"), 10) << out;
  EXPECT_GE(Field(out, "Mean track length"), 3.0) << out;
  const double err = Field(out, "Mean reprojection error");
  EXPECT_GE(err, 0.0) << out;
  EXPECT_LT(err, 0.1) << out;
}

// A camera with lens distortion goes out as COLMAP's own model of it (SIMPLE_RADIAL here), and
// COLMAP reads the model, finds our observations where its lens puts them, and undistorts it.
TEST(ColmapExport, DistortedCameraOpensInModelAnalyzerAndUndistorter) {
  DAGE_REQUIRE_COLMAP();
  SyntheticOptions so;
  so.width = 320;
  so.height = 240;
  so.focal = 262.5;
  so.num_frames = 6;
  so.distortion = DistortionModel::kSimpleRadial;
  so.distortion_params = {-0.15};
  const SyntheticScene sc = GenerateSyntheticScene(so);
  ExportOptions opt;
  opt.max_points = 5000;
  const ColmapModel m = BuildColmapModel(test::FramesOf(sc), test::PredictionFromScene(sc), opt);
  ASSERT_EQ(m.cameras.size(), 1u);
  EXPECT_EQ(m.cameras.begin()->second.model, "SIMPLE_RADIAL");
  EXPECT_EQ(m.cameras.begin()->second.params[3], -0.15);
  test::TempDir t("colmap_lens");
  WriteColmapBinary(m, t / "sparse");
  fs::create_directories(t / "images");
  for (size_t i = 0; i < sc.images.size(); ++i) {
    cv::Mat bgr;
    cv::cvtColor(sc.images[i], bgr, cv::COLOR_RGB2BGR);
    char nm[32];
    std::snprintf(nm, sizeof nm, "%05zu.png", i);
    cv::imwrite(t / ("images/" + std::string(nm)), bgr);
  }
  const std::string out = RunShell("colmap model_analyzer --path " + (t / "sparse"));
  EXPECT_EQ(Field(out, "Cameras"), 1) << out;
  EXPECT_EQ(Field(out, "Registered images"), 6) << out;
  const double err = Field(out, "Mean reprojection error");
  EXPECT_GE(err, 0.0) << out;
  EXPECT_LT(err, 0.1) << out;  // with the lens; without it the border points would be pixels off
  EXPECT_NEAR(ColmapMeanReprojectionError(m), err, 0.02);
  const std::string und = RunShell("colmap image_undistorter --image_path " + (t / "images") + " --input_path " + (t / "sparse") + " --output_path " +
                                   (t / "undistorted"));
  const ColmapModel u = ReadColmapModel(t / "undistorted/sparse");
  ASSERT_EQ(u.images.size(), 6u) << und;
  EXPECT_EQ(u.cameras.begin()->second.model, "PINHOLE") << und;
  EXPECT_TRUE(fs::exists(t / "undistorted/images/00000.png")) << und;
  // COLMAP's undistorted observations agree with its undistorted camera as ours did with the lens.
  EXPECT_LT(ColmapMeanReprojectionError(u), 0.1);
}

TEST(ColmapExport, ConverterRoundTripReproducesOurFiles) {
  DAGE_REQUIRE_COLMAP();
  const auto& sc = test::CachedScene(320, 240, 10);
  ExportOptions opt;
  opt.max_points = 3000;
  const ColmapModel m = BuildColmapModel(test::FramesOf(sc), test::PredictionFromScene(sc), opt);
  test::TempDir t("colmap");
  WriteColmapText(m, t / "ours_txt");
  WriteColmapBinary(m, t / "ours_bin");
  fs::create_directories(t / "theirs_txt");
  fs::create_directories(t / "theirs_bin");
  RunShell("colmap model_converter --input_path " + (t / "ours_bin") + " --output_path " + (t / "theirs_txt") + " --output_type TXT");
  RunShell("colmap model_converter --input_path " + (t / "theirs_txt") + " --output_path " + (t / "theirs_bin") + " --output_type BIN");
  // COLMAP orders records by its hash maps, so compare record by record: its text and its
  // binary (converted back from its text) must hold exactly our model, every double bit-equal.
  for (const std::string sub : {"theirs_txt", "theirs_bin"}) {
    const ColmapModel theirs = sub == "theirs_txt" ? ReadColmapText(t / sub) : ReadColmapBinary(t / sub);
    ASSERT_EQ(theirs.cameras.size(), m.cameras.size()) << sub;
    ASSERT_EQ(theirs.images.size(), m.images.size()) << sub;
    ASSERT_EQ(theirs.points.size(), m.points.size()) << sub;
    int mismatches = 0;
    for (const auto& [id, c] : m.cameras) mismatches += theirs.cameras.at(id).params != c.params || theirs.cameras.at(id).model != c.model;
    for (const auto& [id, im] : m.images) {
      const auto& o = theirs.images.at(id);
      mismatches += o.name != im.name || o.qvec != im.qvec || o.tvec != im.tvec || o.camera_id != im.camera_id;
      if (o.points2d.size() != im.points2d.size()) { ++mismatches; continue; }
      for (size_t k = 0; k < im.points2d.size(); ++k)
        mismatches += o.points2d[k].x != im.points2d[k].x || o.points2d[k].y != im.points2d[k].y || o.points2d[k].point3d_id != im.points2d[k].point3d_id;
    }
    for (const auto& [id, p] : m.points) {
      const auto& o = theirs.points.at(id);
      mismatches += o.xyz != p.xyz || o.rgb != p.rgb || o.error != p.error || o.track.size() != p.track.size();
    }
    EXPECT_EQ(mismatches, 0) << sub;
  }
  // Our own text -> binary -> text is byte-stable.
  const ColmapModel back = ReadColmapBinary(t / "ours_bin");
  WriteColmapText(back, t / "ours_txt2");
  for (const char* f : {"cameras.txt", "images.txt", "points3D.txt"})
    EXPECT_EQ(ReadFile(t / ("ours_txt2/" + std::string(f))), ReadFile(t / ("ours_txt/" + std::string(f)))) << f;
}

TEST(ColmapExport, StereoFusionOnOurDenseWorkspace) {
  DAGE_REQUIRE_COLMAP();
  const auto& sc = test::CachedScene(320, 240, 10);
  const Prediction pred = test::PredictionFromScene(sc);
  const auto frames = test::FramesOf(sc);
  ExportOptions opt;
  opt.max_points = 5000;
  const ColmapModel m = BuildColmapModel(frames, pred, opt);
  test::TempDir t("dense");
  WriteDenseWorkspace(t / "dense", frames, pred, m);
  const std::string out = RunShell("colmap stereo_fusion --workspace_path " + (t / "dense") + " --workspace_format COLMAP --input_type geometric --output_path " +
                              (t / "fused.ply"));
  ASSERT_TRUE(fs::exists(t / "fused.ply")) << out;
  const PointCloud fused = ReadPlyCloud(t / "fused.ply");
  ASSERT_GT(fused.size(), 10000u) << out;
  const auto cm = EvaluateClouds(fused, sc.surface, 0.01 * sc.Extent());
  EXPECT_LT(cm.accuracy_mean, 0.01 * sc.Extent()) << "accuracy " << cm.accuracy_mean << " extent " << sc.Extent();
}

TEST(ColmapExport, OcclusionTestRemovesHiddenObservations) {
  SyntheticOptions so;
  so.width = 240;
  so.height = 180;
  so.focal = 200;
  so.num_frames = 8;
  so.occluding_wall = true;
  const SyntheticScene sc = GenerateSyntheticScene(so);
  const Prediction pred = test::PredictionFromScene(sc);
  auto hidden_fraction = [&](double rel) {
    ExportOptions opt;
    opt.max_points = 8000;
    opt.track_rel_depth = rel;
    const ColmapModel m = BuildColmapModel(test::FramesOf(sc), pred, opt);
    size_t hidden = 0, total = 0;
    for (const auto& [id, p] : m.points)
      for (const auto& t : p.track) {
        const Pose& P = sc.poses[t.image_id - 1];
        const Eigen::Vector3d X(p.xyz[0], p.xyz[1], p.xyz[2]);
        Eigen::Vector3d d = X - P.t;
        const double dist = d.norm();
        const double hit = CastRay(sc.primitives, P.t, d / dist, nullptr, nullptr);
        hidden += hit < dist * (1 - 1e-3);
        ++total;
      }
    return double(hidden) / std::max<size_t>(1, total);
  };
  const double with_test = hidden_fraction(0.02), without = hidden_fraction(1e9);
  EXPECT_GT(without, 0.01) << "the scene should make points hide behind the wall";
  // What remains are grazing observations at the wall's edges, within the depth tolerance.
  EXPECT_LT(with_test, without / 10) << with_test << " vs " << without;
  EXPECT_LT(with_test, 0.01);
}

TEST(ColmapExport, CameraRescaledToOriginalResolutionProjectsExactly) {
  // Intrinsics predicted at 518x392 for 1036x784 originals.
  Intrinsics full;
  full.width = 1036; full.height = 784; full.fx = 900.3; full.fy = 901.7; full.cx = 530.2; full.cy = 380.9;
  const Intrinsics low = full.Rescaled(518, 392);
  Prediction pred;
  FramePrediction f;
  f.name = "a.png";
  f.registered = true;
  f.intrinsics = low;
  f.original_width = 1036;
  f.original_height = 784;
  f.pose.t = {0.1, 0.2, -1.0};
  f.points = cv::Mat(392, 518, CV_32FC3, cv::Scalar(0, 0, 1));
  f.confidence = cv::Mat(392, 518, CV_32F, cv::Scalar(1));
  pred.frames.push_back(f);
  ExportOptions opt;
  opt.keep_single_view = true;
  opt.max_points = 100;
  const ColmapModel m = BuildColmapModel({}, pred, opt);
  const ColmapCamera& cam = m.cameras.at(1);
  ASSERT_EQ(cam.width, 1036u);
  double worst = 0;
  for (double X : {-0.3, 0.0, 0.25})
    for (double Y : {-0.2, 0.1})
      for (double Z : {1.5, 3.0}) {
        const Eigen::Vector3d xc = f.pose.WorldToCamera(Eigen::Vector3d(X, Y, Z));
        // True pixel in COLMAP's convention: OpenCV pixel + 0.5.
        const Eigen::Vector2d truth = full.Project(xc) + Eigen::Vector2d(0.5, 0.5);
        const Eigen::Vector2d ours(cam.params[0] * xc.x() / xc.z() + cam.params[2], cam.params[1] * xc.y() / xc.z() + cam.params[3]);
        worst = std::max(worst, (truth - ours).norm());
      }
  EXPECT_LT(worst, 0.01);
}

TEST(ColmapReaders, RejectBadFiles) {
  const auto& sc = test::CachedScene(320, 240, 10);
  ExportOptions opt;
  opt.max_points = 500;
  const ColmapModel m = BuildColmapModel(test::FramesOf(sc), test::PredictionFromScene(sc), opt);
  test::TempDir t("badcolmap");
  WriteColmapBinary(m, t / "bin");
  WriteColmapText(m, t / "txt");
  // Truncated binary.
  fs::copy(t / "bin", t / "trunc", fs::copy_options::recursive);
  std::string pts = ReadFile(t / "trunc/points3D.bin");
  WriteFileAtomically(t / "trunc/points3D.bin", pts.substr(0, pts.size() - 10));
  EXPECT_THROW(ReadColmapBinary(t / "trunc"), Error);
  // A count larger than the file.
  fs::copy(t / "bin", t / "count", fs::copy_options::recursive);
  std::string cams = ReadFile(t / "count/cameras.bin");
  cams[0] = char(200);
  WriteFileAtomically(t / "count/cameras.bin", cams);
  EXPECT_THROW(ReadColmapBinary(t / "count"), Error);
  // Unknown camera model id.
  fs::copy(t / "bin", t / "model", fs::copy_options::recursive);
  cams = ReadFile(t / "model/cameras.bin");
  cams[12] = char(77);
  WriteFileAtomically(t / "model/cameras.bin", cams);
  try {
    ReadColmapBinary(t / "model");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown model id 77"), std::string::npos) << e.what();
  }
  // A track naming a missing image (text).
  fs::copy(t / "txt", t / "dangling", fs::copy_options::recursive);
  {
    std::ofstream f(t / "dangling/points3D.txt", std::ios::app);
    f << "999999 0 0 1 1 2 3 0.1 4242 0 1 0\n";
  }
  try {
    ReadColmapText(t / "dangling");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing image 4242"), std::string::npos) << e.what();
  }
}

TEST(OtherFormats, BundlerGlbAndPlyFromAPrediction) {
  const auto& sc = test::CachedScene(320, 240, 10);
  const Prediction pred = test::PredictionFromScene(sc);
  auto frames = test::FramesOf(sc);
  test::TempDir t("formats");
  // Frames as ingest records them (the file each came from), for the Bundler image copies.
  fs::create_directories(t / "frames");
  for (size_t i = 0; i < frames.size(); ++i) {
    char nm[32];
    std::snprintf(nm, sizeof nm, "%05zu.png", i);
    cv::Mat bgr;
    cv::cvtColor(frames[i].image, bgr, cv::COLOR_RGB2BGR);
    frames[i].image_path = t / ("frames/" + std::string(nm));
    cv::imwrite(frames[i].image_path, bgr);
  }
  PointCloud cloud;
  for (int k = 0; k < 1000; ++k) {
    cloud.points.push_back(sc.surface.points[k * 7]);
    cloud.colors.push_back({10, 20, 30});
  }
  WritePly(t / "cloud.ply", cloud);
  ExportOptions opt;
  opt.formats = "bundler,glb,ply,colmap-txt";
  opt.max_points = 2000;
  opt.voxel_rel = 0.01;
  RunExport(frames, pred, t / "cloud.ply", "", t / "out", opt);
  // Bundler: header counts match the COLMAP model written alongside.
  std::ifstream b(t / "out/bundler/bundle.out");
  std::string header;
  std::getline(b, header);
  EXPECT_EQ(header, "# Bundle file v0.3");
  size_t ncam = 0, npts = 0;
  b >> ncam >> npts;
  EXPECT_EQ(ncam, 10u);
  const ColmapModel m = ReadColmapText(t / "out/sparse_txt/0");
  EXPECT_EQ(npts, m.points.size());
  EXPECT_GT(npts, 100u);
  EXPECT_TRUE(fs::exists(t / "out/bundler/images/00003.png"));
  // glTF binary: loads with tinygltf, holds the cloud and the camera frusta.
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, t / "out/scene.glb")) << err;
  ASSERT_EQ(model.meshes.size(), 2u);
  EXPECT_EQ(model.meshes[0].primitives[0].mode, TINYGLTF_MODE_POINTS);
  EXPECT_EQ(model.accessors[model.meshes[0].primitives[0].attributes.at("POSITION")].count, 1000u);
  EXPECT_EQ(model.meshes[1].primitives[0].mode, TINYGLTF_MODE_LINE);
  // PLY for MeshLab: the cloud and the sparse points.
  EXPECT_EQ(ReadPlyCloud(t / "out/model.ply").size(), 1000u);
  EXPECT_EQ(ReadPlyCloud(t / "out/sparse.ply").size(), m.points.size());
}

// Bundler's images/ hold the bytes their names promise: a .jpg name is a JPEG, a name without an
// image extension gets .png.
TEST(OtherFormats, BundlerImagesAreInTheFormatTheirNamesSay) {
  test::TempDir t("bundler-names");
  cv::Mat img(24, 32, CV_8UC3, cv::Scalar(10, 200, 30));
  cv::imwrite(t / "00000.png", img);
  cv::imwrite(t / "00001.png", img);
  ColmapModel m;
  ColmapCamera cam;
  cam.id = 1;
  cam.model = "PINHOLE";
  cam.width = 32;
  cam.height = 24;
  cam.params = {30, 30, 16, 12};
  m.cameras[1] = cam;
  for (uint32_t id : {1u, 2u}) {
    ColmapImage im;
    im.id = id;
    im.camera_id = 1;
    im.name = id == 1 ? "IMG_0001.JPG" : "clip_000012";
    m.images[id] = im;
  }
  WriteBundler(t / "b", m, {{"IMG_0001.JPG", t / "00000.png"}, {"clip_000012", t / "00001.png"}});
  const std::string jpg = ReadFile(t / "b/images/IMG_0001.JPG");
  ASSERT_GE(jpg.size(), 3u);
  EXPECT_EQ(jpg.substr(0, 3), "\xff\xd8\xff");
  const std::string png = ReadFile(t / "b/images/clip_000012.png");
  EXPECT_EQ(png.substr(1, 3), "PNG");
  std::ifstream list(t / "b/list.txt");
  std::string l1, l2;
  std::getline(list, l1);
  std::getline(list, l2);
  EXPECT_EQ(l1, "images/IMG_0001.JPG");
  EXPECT_EQ(l2, "images/clip_000012.png");
}
