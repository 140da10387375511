// Evaluation maths on analytic cases, and the dataset loaders on real and fixture files.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "datasets/intrinsics_spec.h"
#include "datasets/loaders.h"
#include "fusion/alignment.h"
#include "base/error.h"
#include "stages/eval/chunk_graph_view.h"
#include "stages/eval/metrics.h"
#include "tests/test_util.h"

using namespace dage;

namespace {
Sim3 KnownSim3() {
  Sim3 T;
  T.s = 2.5;
  T.R = Eigen::AngleAxisd(0.8, Eigen::Vector3d(0.2, 1, -0.3).normalized()).toRotationMatrix();
  T.t = {1, -2, 0.5};
  return T;
}
std::vector<Pose> CircleTrajectory(int n) {
  std::vector<Pose> p(n);
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    p[i].R = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
    p[i].t = {3 * std::cos(a), 0.2 * std::sin(3 * a), 3 * std::sin(a)};
  }
  return p;
}
}  // namespace

TEST(Umeyama, RecoversAKnownSim3Exactly) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<Eigen::Vector3d> a, b;
  const Sim3 T = KnownSim3();
  for (int i = 0; i < 50; ++i) {
    a.emplace_back(U(rng), U(rng), U(rng));
    b.push_back(T(a.back()));
  }
  const Sim3 E = Umeyama(a, b, true);
  EXPECT_NEAR(E.s, T.s, 1e-10);
  EXPECT_LT((E.R - T.R).norm(), 1e-10);
  EXPECT_LT((E.t - T.t).norm(), 1e-10);
  const Sim3 R = Umeyama(a, a, false);
  EXPECT_NEAR(R.s, 1.0, 1e-12);
}

TEST(Trajectory, AteOfAKnownPerturbation) {
  const auto gt = CircleTrajectory(20);
  // Estimate = Sim3(gt) with every other centre pushed 0.1 along z: after alignment (which
  // absorbs the mean offset) the errors are +-0.05, so ATE RMSE is exactly 0.05.
  const Sim3 T = KnownSim3().Inverse();
  std::vector<Pose> est = gt;
  for (size_t i = 0; i < est.size(); ++i) {
    Eigen::Vector3d c = gt[i].t + Eigen::Vector3d(0, 0, i % 2 ? 0.1 : 0.0);
    est[i].t = T(c);
    est[i].R = T.R * gt[i].R;
  }
  const auto m = EvaluateTrajectory(est, gt, true);
  EXPECT_NEAR(m.ate_rmse, 0.05, 1e-3);
  EXPECT_LT(m.rotation_error_mean_deg, 0.01);
  const auto exact = EvaluateTrajectory(gt, gt, false);
  EXPECT_LT(exact.ate_rmse, 1e-12);
  EXPECT_LT(exact.rpe_trans_all, 1e-12);
}

TEST(Trajectory, RpeOfAKnownRotationDrift) {
  const auto gt = CircleTrajectory(10);
  std::vector<Pose> est = gt;
  // One frame rotated by 2 degrees in place: the two consecutive pairs it belongs to carry
  // 2 degrees each, all others 0.
  est[5].R = est[5].R * Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const auto m = EvaluateTrajectory(est, gt, false);
  EXPECT_NEAR(m.rpe_rot_consecutive_deg, std::sqrt(2 * 4.0 / 9), 1e-6);
  // The orientation alignment spreads the single 2-degree error: 9/10 of it stays on frame 5.
  EXPECT_NEAR(m.rotation_errors_deg[5], 1.8, 0.01);
}

TEST(CloudMetrics, KnownOffset) {
  PointCloud a, b;
  for (int x = 0; x < 60; ++x)
    for (int y = 0; y < 60; ++y) {
      a.points.emplace_back(x * 0.01f, y * 0.01f, 0.f);
      a.normals.emplace_back(0, 0, 1);
      b.points.emplace_back(x * 0.01f, y * 0.01f, 0.003f);
      b.normals.emplace_back(0, 0, -1);
    }
  const auto m = EvaluateClouds(b, a, 0.005);
  EXPECT_NEAR(m.accuracy_mean, 0.003, 1e-6);
  EXPECT_NEAR(m.completeness_mean, 0.003, 1e-6);
  EXPECT_NEAR(m.normal_consistency, 1.0, 1e-6);
  EXPECT_NEAR(m.fscore, 1.0, 1e-9);
  const auto tight = EvaluateClouds(b, a, 0.002);
  EXPECT_NEAR(tight.fscore, 0.0, 1e-9);
}

TEST(DepthMetrics, KnownScale) {
  cv::Mat gt(10, 10, CV_32F), pred(10, 10, CV_32F);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) {
      gt.at<float>(y, x) = 1.0f + 0.1f * x;
      pred.at<float>(y, x) = gt.at<float>(y, x) / 3.0f;
    }
  pred.at<float>(0, 0) = 0;  // one invalid prediction: coverage 99 %
  auto m = EvaluateDepth({pred}, {gt}, false, 1.25);
  EXPECT_NEAR(m.scale, 3.0, 1e-5);
  EXPECT_NEAR(m.abs_rel, 0.0, 1e-6);
  EXPECT_NEAR(m.delta, 1.0, 1e-12);
  EXPECT_NEAR(m.coverage, 0.99, 1e-12);
  // 10 % relative error everywhere after the median scale: AbsRel 0.1 on half the pixels.
  cv::Mat p2 = gt.clone();
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 10; ++x) p2.at<float>(y, x) *= 1.1f;
  m = EvaluateDepth({p2}, {gt}, false, 1.25);
  EXPECT_NEAR(m.abs_rel, 0.05, 0.006);
}

TEST(Loaders, MiddleburyTemple) {
  DAGE_REQUIRE_SHARED("datasets/templeSparseRing");
  const GroundTruth gt = LoadGroundTruth(test::SharedDir() + "/datasets/templeSparseRing");
  ASSERT_EQ(gt.size(), 16u);
  EXPECT_EQ(gt.names[0], "templeSR0001.png");
  EXPECT_NEAR(gt.intrinsics[0].fx, 1520.4, 1e-9);
  EXPECT_EQ(gt.intrinsics[0].width, 640);
  // Camera 1 centre = -R^T t from the par file.
  Eigen::Matrix3d R;
  R << 0.02187598221295043, 0.98329680886213122, -0.18068986436368856, 0.99856708067455469, -0.012661146464239256, 0.051995007099799977,
      0.048838783720684995, -0.18156839221560722, -0.98216479887691122;
  const Eigen::Vector3d t(-0.0726637729648, 0.0223360353405, 0.614604845959);
  EXPECT_LT((gt.poses[0].t - (-R.transpose() * t)).norm(), 1e-12);
}

TEST(Loaders, SevenScenesSelection) {
  DAGE_REQUIRE_SHARED("datasets/7scenes-seq");
  const GroundTruth gt = LoadGroundTruth(test::SharedDir() + "/datasets/7scenes-seq?every=4");
  ASSERT_EQ(gt.size(), 50u);
  ASSERT_TRUE(gt.HasDepth());
  EXPECT_EQ(gt.depth[0].type(), CV_32F);
  double mx = 0;
  cv::minMaxLoc(gt.depth[0], nullptr, &mx);
  EXPECT_GT(mx, 0.8);
  EXPECT_LT(mx, 8.0);
  EXPECT_NEAR(gt.intrinsics[3].fx, 585.0, 1e-12);
  EXPECT_NEAR(gt.poses[0].R.determinant(), 1.0, 1e-9);
}

TEST(Loaders, DtuCamFixture) {
  test::TempDir t("dtu");
  std::filesystem::create_directories(t / "Cameras");
  std::ofstream(t / "Cameras/00000000_cam.txt") << "extrinsic\n1 0 0 0.1\n0 1 0 0.2\n0 0 1 0.3\n0 0 0 1\n\nintrinsic\n2892.33 0 823.2\n0 2883.17 619.07\n0 0 1\n\n425 2.5\n";
  const GroundTruth gt = LoadGroundTruth(t.path());
  ASSERT_EQ(gt.size(), 1u);
  EXPECT_NEAR(gt.intrinsics[0].fx, 2892.33, 1e-9);
  EXPECT_LT((gt.poses[0].t - Eigen::Vector3d(-0.1, -0.2, -0.3)).norm(), 1e-12);
}

TEST(Loaders, RobovisionFixtureAndItsIntrinsicsForReconstruction) {
  test::TempDir t("robovision");
  auto halcon = [](double focus, double cx) {
    std::ostringstream s;
    s << "ParGroup: Camera: Parameter;\n\t\"Internal camera parameters\";\n\nFocus:foc:\t" << focus << ";\n\tDOUBLE:0.0:;\n"
      << "Poly1:poly1:\t0;\nSx:sx:\t5e-06;\nSy:sy:\t5.5e-06;\nCx:cx:\t" << cx << ";\nCy:cy:\t490.5;\n"
      << "ImageWidth:imgw:\t1280;\nImageHeight:imgh:\t1024;\n";
    return s.str();
  };
  std::ofstream(t / "intrinsics_camera01.txt") << halcon(0.0165, 660);
  std::ofstream(t / "intrinsics_camera02.txt") << halcon(0.0170, 650);
  // Camera 1 looks along +z from (0, 0, -0.2); camera 2 is turned 90 degrees about y.
  std::ofstream(t / "extrinsics_camera01.txt") << "1 0 0 0  0 1 0 0  0 0 1 -0.2\n";
  std::ofstream(t / "extrinsics_camera02.txt") << "0 0 -1 0.2  0 1 0 0  1 0 0 0\n";
  const GroundTruth gt = LoadGroundTruth(t.path());
  ASSERT_EQ(gt.size(), 2u);
  EXPECT_EQ(gt.names[1], "image_camera02.png");
  EXPECT_NEAR(gt.intrinsics[0].fx, 3300.0, 1e-9);
  EXPECT_NEAR(gt.intrinsics[0].fy, 3000.0, 1e-9);
  EXPECT_NEAR(gt.intrinsics[1].cx, 650.0, 1e-12);
  EXPECT_LT((gt.poses[0].t - Eigen::Vector3d(0, 0, -0.2)).norm(), 1e-12);
  EXPECT_LT((gt.poses[1].R * Eigen::Vector3d::UnitZ() - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-12);
  // The capture as --intrinsics: per image, by name and by stem.
  const KnownIntrinsics k = ParseKnownIntrinsics(t.path());
  ASSERT_TRUE(k.PerImage());
  EXPECT_NEAR(k.For("image_camera02.png", 1280, 1024)->fx, 3400.0, 1e-9);
  EXPECT_NEAR(k.For("image_camera01", 640, 512)->fx, 1650.0, 1e-9);  // rescaled to a half-size frame
  EXPECT_FALSE(k.For("image_camera03.png", 1280, 1024).has_value());
}

TEST(Loaders, IntrinsicsSpecForms) {
  test::TempDir t("intr");
  EXPECT_TRUE(ParseKnownIntrinsics("585,586,320,240").shared.has_value());
  std::ofstream(t / "one.txt") << "585 586 320 240 640 480\n";
  const KnownIntrinsics one = ParseKnownIntrinsics(t / "one.txt");
  ASSERT_TRUE(one.shared.has_value());
  EXPECT_NEAR(one.For("x.png", 320, 240)->fx, 292.5, 1e-12);
  // A rig file: names may start with digits; comments and blank lines are skipped.
  std::ofstream(t / "rig.txt") << "# name fx fy cx cy\n0001.png 500 501 320 240\n\nleft.jpg 700 700 310 250 # the other camera\n";
  const KnownIntrinsics rig = ParseKnownIntrinsics(t / "rig.txt");
  ASSERT_TRUE(rig.PerImage());
  EXPECT_NEAR(rig.For("0001.png", 640, 480)->fy, 501.0, 1e-12);
  EXPECT_NEAR(rig.For("left.jpg", 640, 480)->cx, 310.0, 1e-12);
  std::ofstream(t / "bad.txt") << "0001.png 500 501\n";
  try {
    ParseKnownIntrinsics(t / "bad.txt");
    ADD_FAILURE() << "a short rig line was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt:1"), std::string::npos) << e.what();
  }
}

TEST(Loaders, TumFixture) {
  test::TempDir t("tum");
  std::filesystem::create_directories(t / "rgb");
  cv::imwrite(t / "rgb/1.000000.png", cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)));
  std::ofstream(t / "rgb.txt") << "# color images\n1.000000 rgb/1.000000.png\n2.000000 rgb/2.png\n";
  std::ofstream(t / "groundtruth.txt") << "# ground truth\n1.005 1 2 3 0 0 0 1\n5.0 0 0 0 0 0 0 1\n";
  const GroundTruth gt = LoadGroundTruth(t.path());
  ASSERT_EQ(gt.size(), 1u);  // frame 2 has no pose within 20 ms
  EXPECT_LT((gt.poses[0].t - Eigen::Vector3d(1, 2, 3)).norm(), 1e-12);
  EXPECT_EQ(gt.intrinsics[0].width, 64);
}

TEST(Loaders, TransformsJsonConvertsOpenGlAxes) {
  test::TempDir t("nerf");
  std::ofstream(t / "transforms.json") << R"({"camera_angle_x": 1.0, "w": 100, "h": 80,
    "frames": [{"file_path": "./a.png", "transform_matrix": [[1,0,0,1],[0,1,0,2],[0,0,1,3],[0,0,0,1]]}]})";
  const GroundTruth gt = LoadGroundTruth(t / "transforms.json");
  ASSERT_EQ(gt.size(), 1u);
  // OpenGL looks down -z with y up: in OpenCV axes the camera's y and z columns flip.
  EXPECT_NEAR(gt.poses[0].R(1, 1), -1.0, 1e-12);
  EXPECT_NEAR(gt.poses[0].R(2, 2), -1.0, 1e-12);
  EXPECT_NEAR(gt.intrinsics[0].fx, 50.0 / std::tan(0.5), 1e-9);
  EXPECT_NEAR(gt.intrinsics[0].cx, 49.5, 1e-12);
}

TEST(Loaders, PlainPosesRejectNegativeFocal) {
  test::TempDir t("plain");
  std::ofstream(t / "poses.txt") << "a.png -500 500 320 240 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  EXPECT_THROW(LoadGroundTruth(t / "poses.txt"), Error);
}

// The report's chunk view: frames grouped by the chunk that gave them, accepted loops as edges
// between the aligned centres of their two frames (frames not aligned drop out), rejected loops
// listed with their reason.
TEST(ChunkGraphView, GroupsFramesByChunkAndDrawsOnlyAcceptedLoops) {
  const nlohmann::json graph = {
      {"chunk_size", 4}, {"overlap", 2}, {"alignment", "Sim(3)"},
      {"chunks", {{{"index", 0}}, {{"index", 1}, {"fit_to_previous", {{"median_residual_rel", 0.01}}}}}},
      {"frame_chunk", {0, 0, 0, 1, 1, -1}},
      {"loops",
       {{{"i", 0}, {"j", 4}, {"frame_i", "a"}, {"frame_j", "e"}, {"chunks", {0, 1}}, {"similarity", 0.5}, {"accepted", true}},
        {{"i", 1}, {"j", 5}, {"frame_i", "b"}, {"frame_j", "f"}, {"chunks", {0, 1}}, {"similarity", 0.4}, {"accepted", true}},
        {{"i", 2}, {"j", 3}, {"frame_i", "c"}, {"frame_j", "d"}, {"chunks", {0, 1}}, {"similarity", 0.3}, {"accepted", false},
         {"reason", "the ends do not see one place"}}}}};
  // Centres of frames 0, 1, 3, 4 only (2 and 5 not aligned).
  const std::vector<int> frames = {0, 1, 3, 4};
  const ChunkGraphView v = MakeChunkGraphView(graph, frames);
  EXPECT_EQ(v.chunks, 2);
  EXPECT_EQ(v.loops_accepted, 2);
  EXPECT_EQ(v.loops_rejected, 1);
  ASSERT_EQ(v.centres_of_chunk.size(), 2u);
  EXPECT_EQ(v.centres_of_chunk[0], (std::vector<int>{0, 1}));
  EXPECT_EQ(v.centres_of_chunk[1], (std::vector<int>{2, 3}));
  ASSERT_EQ(v.loop_edges.size(), 1u);  // the loop to frame 5 has no aligned centre
  EXPECT_EQ(v.loop_edges[0], std::make_pair(0, 3));
  const std::vector<Eigen::Vector3d> centres = {{0, 0, 0}, {1, 0, 0}, {2, 1, 0}, {3, 1, 0}};
  const std::string html = ChunkGraphSection(graph, v, centres, "m");
  EXPECT_NE(html.find("Trajectory by chunk"), std::string::npos);
  EXPECT_NE(html.find("rejected: the ends do not see one place"), std::string::npos);
  EXPECT_NE(html.find("2 loops accepted, 1 rejected"), std::string::npos);
}
