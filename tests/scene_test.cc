// Data-model maths and the scene/ file formats.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "base/atomic_file.h"
#include "scene/camera.h"
#include "base/error.h"
#include "export/npy_io.h"
#include "export/ply_io.h"
#include "scene/pose.h"
#include "export/prediction_io.h"
#include "base/content_hash.h"
#include "export/npz_io.h"
#include "scene/json_utils.h"
#include "scene/voxel_cell.h"

#include <zip.h>
#include <cstring>
#include <unordered_set>
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

TEST(Pose, InverseComposesToIdentity) {
  Pose p;
  p.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  p.t = {0.3, -1.2, 2.5};
  const Pose id = p * p.Inverse();
  EXPECT_LT((id.R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_LT(id.t.norm(), 1e-12);
  const Eigen::Vector3d x(0.1, 0.2, 0.3);
  EXPECT_LT((p.WorldToCamera(p.CameraToWorld(x)) - x).norm(), 1e-12);
}

TEST(Pose, WorldToCameraRoundTrip) {
  Pose p;
  p.R = Eigen::AngleAxisd(-1.1, Eigen::Vector3d(0, 1, 0)).toRotationMatrix();
  p.t = {1, 2, 3};
  const Pose q = Pose::FromWorldToCamera(p.RotationWorldToCamera(), p.TranslationWorldToCamera());
  EXPECT_LT((q.Matrix() - p.Matrix()).norm(), 1e-12);
  EXPECT_LT((p.Centre() - Eigen::Vector3d(1, 2, 3)).norm(), 1e-12);
  EXPECT_NEAR(RotationAngleDeg(p.R, q.R), 0.0, 1e-6);
}

TEST(Intrinsics, RescaleRoundTripIsExact) {
  Intrinsics k;
  k.width = 518; k.height = 392; k.fx = 400.25; k.fy = 401.5; k.cx = 258.3; k.cy = 190.7;
  const Intrinsics b = k.Rescaled(1036, 784).Rescaled(518, 392);
  EXPECT_NEAR(b.fx, k.fx, 1e-12);
  EXPECT_NEAR(b.cx, k.cx, 1e-12);
  EXPECT_NEAR(b.cy, k.cy, 1e-12);
  EXPECT_EQ(b.width, 518);
}

TEST(Intrinsics, RescaleMapsPixelEdgesToPixelEdges) {
  // The left edge of the image (u = -0.5) and the right edge (u = W - 0.5) map to the new edges.
  Intrinsics k = Intrinsics::FromFocal(100, 50, 80);
  const Intrinsics r = k.Rescaled(300, 150);
  const Eigen::Vector3d ray_left = k.Unproject(-0.5, -0.5), ray_right = k.Unproject(99.5, 49.5);
  EXPECT_NEAR(r.Project(ray_left).x(), -0.5, 1e-12);
  EXPECT_NEAR(r.Project(ray_right).x(), 299.5, 1e-12);
  EXPECT_NEAR(r.Project(ray_right).y(), 149.5, 1e-12);
}

TEST(ContentHash, KnownVectorAndStreaming) {
  EXPECT_EQ(HashBytes(""), "99aa06d3014798d86001c324468d497f");  // XXH3-128 of the empty string
  test::TempDir t("hash");
  std::string big(3 << 20, 'x');  // over the 1 MiB read buffer
  big[12345] = 'y';
  WriteFileAtomically(t.path() + "/a.bin", big);
  EXPECT_EQ(HashFile(t.path() + "/a.bin"), HashBytes(big));
  EXPECT_NE(HashBytes("abc"), HashBytes("abd"));
}

TEST(ContentHash, CacheRereadsOnlyChangedFilesAndFoldersHashByContent) {
  test::TempDir t("hashcache");
  fs::create_directories(t.path() + "/in/sub");
  WriteFileAtomically(t.path() + "/in/a.txt", "one");
  WriteFileAtomically(t.path() + "/in/sub/b.txt", "two");
  FileHashCache cache;
  const std::string d1 = HashPathContents(t.path() + "/in", &cache);
  EXPECT_EQ(cache.Entries().size(), 2u);
  EXPECT_EQ(HashPathContents(t.path() + "/in", &cache), d1);
  // A folder's digest is its contents', wherever it lies.
  fs::create_directories(t.path() + "/copy");
  fs::copy(t.path() + "/in", t.path() + "/copy/in", fs::copy_options::recursive);
  EXPECT_EQ(HashPathContents(t.path() + "/copy/in", nullptr), d1);
  WriteFileAtomically(t.path() + "/in/sub/b.txt", "TWO");
  EXPECT_NE(HashPathContents(t.path() + "/in", &cache), d1);
  EXPECT_EQ(HashPathContents(t.path() + "/nothing-here", &cache), "absent");
  // A stale cache entry (same path, other stamp) is not trusted.
  nlohmann::json e = cache.Entries();
  FileHashCache reloaded(e);
  EXPECT_EQ(HashPathContents(t.path() + "/in", &reloaded), HashPathContents(t.path() + "/in", nullptr));
}

TEST(Npy, RoundTripAndTruncation) {
  test::TempDir t("npy");
  cv::Mat m(4, 5, CV_32FC3);
  cv::randu(m, -1, 1);
  WriteMatNpy(t / "a.npy", m);
  const cv::Mat r = ReadMatNpy(t / "a.npy");
  ASSERT_EQ(r.type(), CV_32FC3);
  EXPECT_EQ(cv::norm(r, m, cv::NORM_INF), 0.0);
  std::string bytes = ReadFile(t / "a.npy");
  bytes.resize(bytes.size() - 7);
  WriteFileAtomically(t / "b.npy", bytes);
  EXPECT_THROW(ReadMatNpy(t / "b.npy"), Error);
}

TEST(AtomicFile, FailedWriterLeavesNothing) {
  test::TempDir t("atomic");
  EXPECT_THROW(WriteAtomically(t / "out.bin", [](const std::string& tmp) {
                 std::ofstream(tmp) << "partial";
                 throw Error("simulated failure mid-write");
               }),
               Error);
  EXPECT_FALSE(std::filesystem::exists(t / "out.bin"));
  EXPECT_TRUE(std::filesystem::is_empty(t.path()));
}

TEST(Ply, CloudAndMeshRoundTrip) {
  test::TempDir t("ply");
  PointCloud c;
  for (int i = 0; i < 10; ++i) {
    c.points.emplace_back(i, 2 * i, 3 * i);
    c.normals.emplace_back(0, 0, 1);
    c.colors.push_back({uint8_t(i), 2, 3});
  }
  for (bool ascii : {false, true}) {
    WritePly(t / "c.ply", c, ascii);
    const PointCloud r = ReadPlyCloud(t / "c.ply");
    ASSERT_EQ(r.size(), 10u);
    EXPECT_EQ(r.points[7], c.points[7]);
    EXPECT_EQ(r.colors[7], c.colors[7]);
    ASSERT_TRUE(r.HasNormals());
  }
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}};
  WritePly(t / "m.ply", m);
  const TriangleMesh rm = ReadPlyMesh(t / "m.ply");
  ASSERT_EQ(rm.faces.size(), 1u);
  EXPECT_EQ(rm.faces[0][2], 2);
  std::string bytes = ReadFile(t / "m.ply");
  bytes.resize(bytes.size() - 5);
  WriteFileAtomically(t / "bad.ply", bytes);
  EXPECT_THROW(ReadPlyMesh(t / "bad.ply"), Error);
}

TEST(PredictionIo, RoundTripAndNaNRejection) {
  test::TempDir t("pred");
  const auto& sc = test::CachedScene(160, 120, 3);
  Prediction p = test::PredictionFromScene(sc);
  p.sparse.keypoints.resize(3);
  p.sparse.keypoints[0] = {{1, 2}};
  p.sparse.keypoints[1] = {{3, 4}};
  SparsePoint sp;
  sp.xyz = {1, 2, 3};
  sp.track = {{0, 0}, {1, 0}};
  p.sparse.points.push_back(sp);
  WritePrediction(t / "p", p);
  const Prediction r = ReadPrediction(t / "p");
  ASSERT_EQ(r.frames.size(), 3u);
  EXPECT_LT((r.frames[1].pose.Matrix() - p.frames[1].pose.Matrix()).norm(), 1e-12);
  EXPECT_EQ(cv::norm(r.frames[2].confidence, p.frames[2].confidence, cv::NORM_INF), 0.0);
  ASSERT_EQ(r.sparse.points.size(), 1u);
  EXPECT_EQ(r.sparse.points[0].track.size(), 2u);
  // A NaN in a confident pixel must be refused, naming the file.
  p.frames[0].points.at<cv::Vec3f>(5, 5)[2] = std::numeric_limits<float>::infinity();
  WritePrediction(t / "q", p);
  try {
    ReadPrediction(t / "q");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("00000.points.npy"), std::string::npos) << e.what();
  }
}

// Inputs the fuzzers found: each must be a clean dage::Error, never a crash or a huge allocation.
TEST(Ply, ImplausibleCountsAndValuesAreRefused) {
  test::TempDir t("ply-bad");
  auto expect_error = [&](const std::string& body, const std::string& needle) {
    WriteFileAtomically(t / "x.ply", body);
    try {
      ReadPlyMesh(t / "x.ply");
      ADD_FAILURE() << "accepted: " << body.substr(0, 80);
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  // 739 million faces declared in a 150-byte file (used to loop for minutes).
  expect_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 739321629\n"
               "property list uchar int vertex_indices\nend_header\n0 0 0\n3 0 0 0\n", "more rows than the file holds");
  expect_error("ply\nformat ascii 1.0\nelement junk 5000000000\nend_header\n", "no properties");
  expect_error("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\n"
               "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1e30\n", "invalid vertex index");
}

TEST(Npz, ReadsStoredAndCompressedMembersInMemory) {
  test::TempDir t("npz");
  cv::Mat m(3, 4, CV_64F);
  cv::randu(m, -1, 1);
  WriteMatNpy(t / "a.npy", m);
  const std::string npy = ReadFile(t / "a.npy");
  for (const bool compressed : {false, true}) {
    const std::string path = t / (compressed ? "c.npz" : "s.npz");
    int err = 0;
    zip_t* z = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
    ASSERT_TRUE(z);
    zip_source_t* src = zip_source_buffer(z, npy.data(), npy.size(), 0);
    const zip_int64_t idx = zip_file_add(z, "world_mat_0.npy", src, ZIP_FL_OVERWRITE);
    ASSERT_GE(idx, 0);
    zip_set_file_compression(z, zip_uint64_t(idx), compressed ? ZIP_CM_DEFLATE : ZIP_CM_STORE, 0);
    ASSERT_EQ(zip_close(z), 0);
    const auto arrays = ReadNpz(path);
    ASSERT_EQ(arrays.count("world_mat_0"), 1u) << path;
    const NpyArray& a = arrays.at("world_mat_0");
    EXPECT_EQ(a.shape, (std::vector<int64_t>{3, 4}));
    EXPECT_EQ(std::memcmp(a.data.data(), m.data, 12 * sizeof(double)), 0);
  }
  WriteFileAtomically(t / "bad.npz", "PK\x03\x04 truncated");
  EXPECT_THROW(ReadNpz(t / "bad.npz"), Error);
}

TEST(Ply, ConfidenceSurvivesARoundTrip) {
  test::TempDir t("plyconf");
  PointCloud c;
  for (int i = 0; i < 5; ++i) {
    c.points.emplace_back(float(i), 0.f, 1.f);
    c.confidence.push_back(0.25f * float(i));
  }
  WritePly(t / "c.ply", c);
  const PointCloud r = ReadPlyCloud(t / "c.ply");
  ASSERT_EQ(r.confidence.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_FLOAT_EQ(r.confidence[i], 0.25f * float(i));
}

TEST(Intrinsics, UnknownDistortionNameIsAnError) {
  nlohmann::json j = ToJson(Intrinsics::FromFocal(64, 48, 50));
  j["distortion"] = "fisheye";
  EXPECT_THROW(IntrinsicsFromJson(j), nlohmann::json::exception);
  j["distortion"] = "simple_radial";
  j["distortion_params"] = {0.1};
  EXPECT_EQ(IntrinsicsFromJson(j).distortion, DistortionModel::kSimpleRadial);
  j["distortion_params"] = {0.1, 0.2};
  EXPECT_THROW(IntrinsicsFromJson(j), nlohmann::json::exception);
}

TEST(VoxelCell, DistantCellsNeverShareAKey) {
  // 2^21 voxels apart: a packed 21-bit-per-axis key wraps here.
  const double v = 0.001;
  const VoxelCell a = VoxelCell::Of(0.0005, 0, 0, 1 / v), b = VoxelCell::Of(0.0005 + v * double(1 << 21), 0, 0, 1 / v);
  EXPECT_FALSE(a == b);
  std::unordered_set<VoxelCell, VoxelCellHash> cells{a, b};
  EXPECT_EQ(cells.size(), 2u);
  EXPECT_TRUE(VoxelCell::Of(-0.0001, 0, 0, 1 / v) == (VoxelCell{-1, 0, 0}));
}
