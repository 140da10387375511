// A stage that changes poses (fuse with ICP) writes them as its prediction, and the stages
// after it (export, eval) use them: one frame's pose is perturbed by 2 % of the extent; with ICP
// the exported COLMAP model and the eval stage see it corrected, without ICP they see it moved.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "export/colmap_model.h"
#include "export/prediction_io.h"
#include "pipeline/pipeline.h"
#include "scene/json_utils.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {

constexpr int kPerturbed = 5;

double Extent(const SyntheticScene& sc) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
  for (size_t i = 0; i < sc.depth.size(); ++i)
    for (int y = 0; y < sc.depth[i].rows; y += 4)
      for (int x = 0; x < sc.depth[i].cols; x += 4) {
        const float z = sc.depth[i].at<float>(y, x);
        if (!(z > 0)) continue;
        const Eigen::Vector3d X = sc.poses[i].CameraToWorld(sc.intrinsics.Unproject(x, y) * z);
        lo = lo.cwiseMin(X);
        hi = hi.cwiseMax(X);
      }
  return (hi - lo).norm();
}

// Camera centre error of the perturbed frame (fraction of the extent) in the exported model and
// in the eval stage's per-frame table.
struct Errors {
  double exported = 0, evaluated = 0;
};

Errors RunWithIcp(bool icp) {
  const SyntheticScene& sc = test::CachedScene(320, 240, 10);
  const std::string scene_dir = test::CachedSceneDir(320, 240, 10);
  test::TempDir t(icp ? "pose-flow-icp" : "pose-flow");
  const std::string ws = t / "ws";
  PipelineOptions o;
  o.ingest.input = scene_dir + "/images";
  o.core.classical.dense = false;
  RunOptions run;
  run.workspace = ws;
  run.until_stage = "core";
  RunPipeline(o, run);
  // The core's output replaced by exact poses and pointmaps, one pose moved by 2 % of the extent.
  const double extent = Extent(sc);
  Prediction pred = test::PredictionFromScene(sc);
  pred.frames[kPerturbed].pose.t += 0.02 * extent * Eigen::Vector3d(1, 1, 0).normalized();
  WritePrediction(ws + "/core", pred);
  o.fuse.icp = icp;
  o.fuse.icp_max_translation_rel = 0.05;
  o.fuse.min_consistent_views = 0;
  o.mesh.method = "none";
  o.exporter.formats = "colmap-txt";
  o.eval.gt = scene_dir;
  run.until_stage = "eval";
  run.from_stage = "fuse";
  run.reuse_earlier_stages = true;  // the core's folder was replaced by hand
  RunPipeline(o, run);

  Errors e;
  const ColmapModel m = ReadColmapText(ws + "/export/sparse_txt/0");
  for (const auto& [id, im] : m.images) {
    if (im.name != pred.frames[kPerturbed].name) continue;
    const Eigen::Matrix3d R = Eigen::Quaterniond(im.qvec[0], im.qvec[1], im.qvec[2], im.qvec[3]).toRotationMatrix();
    const Eigen::Vector3d c = -R.transpose() * Eigen::Vector3d(im.tvec[0], im.tvec[1], im.tvec[2]);
    e.exported = (c - sc.poses[kPerturbed].Centre()).norm() / extent;
  }
  std::ifstream csv(ws + "/eval/per_frame.csv");
  std::string line;
  std::getline(csv, line);
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string name, reg, pos;
    std::getline(ss, name, ',');
    std::getline(ss, reg, ',');
    std::getline(ss, pos, ',');
    if (name == pred.frames[kPerturbed].name) e.evaluated = std::stod(pos) / extent;
  }
  // The fuse stage says what it moved.
  const auto rep = ReadJsonFile(ws + "/fuse/report.json");
  EXPECT_EQ(fs::exists(ws + "/fuse/prediction.json"), icp);
  if (icp) {
    EXPECT_FALSE(rep["icp_moved"].empty());
  }
  return e;
}

}  // namespace

TEST(PoseFlow, IcpCorrectedPosesReachExportAndEval) {
  const Errors with = RunWithIcp(true);
  std::printf("[ icp ] perturbed frame after ICP: exported %.5f, evaluated %.5f of the extent\n", with.exported, with.evaluated);
  EXPECT_LT(with.exported, 0.002);
  EXPECT_LT(with.evaluated, 0.002);
}

TEST(PoseFlow, WithoutIcpTheExportKeepsThePerturbedPose) {
  const Errors without = RunWithIcp(false);
  std::printf("[ icp ] perturbed frame without ICP: exported %.5f, evaluated %.5f of the extent\n", without.exported, without.evaluated);
  EXPECT_NEAR(without.exported, 0.02, 0.001);
  EXPECT_GT(without.evaluated, 0.01);
}
