// Chunked reconstruction: the chunk plan, the robust Sim(3) fit, the pose graph, and the whole
// chunk / loop / pose-graph machinery on long synthetic trajectories answered by a ground-truth
// test core (each chunk in its own gauge with drift and noise), plus a classical run in chunks.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "base/error.h"
#include "base/json_file.h"
#include "datasets/synthetic_scene.h"
#include "export/prediction_io.h"
#include "scene/json_utils.h"
#include "fusion/alignment.h"
#include "stages/core/chunks/chunk_plan.h"
#include "stages/core/chunks/chunked_run.h"
#include "stages/core/chunks/pose_graph.h"
#include "tests/ground_truth_core.h"
#include "tests/test_util.h"

namespace dage {
namespace {

Sim3 RandomSim3(std::mt19937& g) {
  std::uniform_real_distribution<double> u(-1, 1);
  Sim3 s;
  s.s = std::exp(u(g));
  s.R = Eigen::Quaterniond(u(g), u(g), u(g), u(g)).normalized().toRotationMatrix();
  s.t = 3 * Eigen::Vector3d(u(g), u(g), u(g));
  return s;
}

TEST(ChunkPlan, CoversTheSequenceWithTheOverlapAndFullSizeChunks) {
  const auto c = PlanChunks(100, 30, 10);
  ASSERT_EQ(c.size(), 5u);
  EXPECT_EQ(c[0].begin, 0);
  EXPECT_EQ(c[1].begin, 20);
  EXPECT_EQ(c.back().end, 100);
  for (size_t k = 0; k < c.size(); ++k) EXPECT_EQ(c[k].size(), 30);
  for (size_t k = 1; k < c.size(); ++k) EXPECT_GE(c[k - 1].end - c[k].begin, 10);
  EXPECT_EQ(PlanChunks(20, 30, 10).size(), 1u);
  EXPECT_THROW(PlanChunks(100, 30, 30), Error);
  // Each shared stretch is split in the middle.
  const auto owner = OwnerChunks(c, 100);
  EXPECT_EQ(owner[0], 0);
  EXPECT_EQ(owner[24], 0);
  EXPECT_EQ(owner[26], 1);
  EXPECT_EQ(owner[99], int(c.size()) - 1);
}

TEST(RobustSim3, RecoversASimilarityThroughWeightsAndOutliers) {
  std::mt19937 g(3);
  std::uniform_real_distribution<double> u(-1, 1);
  const Sim3 truth = RandomSim3(g);
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<double> w;
  for (int i = 0; i < 400; ++i) {
    const Eigen::Vector3d x(u(g), u(g), 2 + u(g));
    src.push_back(x);
    Eigen::Vector3d y = truth(x);
    if (i % 5 == 0) y += 2.0 * Eigen::Vector3d(u(g), u(g), u(g)) * truth.s;  // 20 % gross outliers
    dst.push_back(y);
    w.push_back(0.5 + 0.5 * (i % 3));
  }
  RobustSim3Options o;
  o.huber_delta = 0.01 * truth.s;
  o.iterations = 30;
  const RobustSim3Result r = RobustSim3(src, dst, w, true, o);
  EXPECT_NEAR(r.transform.s / truth.s, 1.0, 1e-3);
  EXPECT_LT(RotationAngleDeg(r.transform.R, truth.R), 0.05);
  EXPECT_LT((r.transform.t - truth.t).norm(), 1e-2 * truth.s);
  EXPECT_NEAR(r.inlier_share, 0.8, 0.05);
  // Without outliers the weighted closed form is exact.
  std::vector<Eigen::Vector3d> clean;
  for (const auto& x : src) clean.push_back(truth(x));
  const Sim3 e = WeightedUmeyama(src, clean, w, true);
  EXPECT_NEAR(e.s, truth.s, 1e-9 * truth.s);
  EXPECT_LT((e.t - truth.t).norm(), 1e-8);
}

TEST(PoseGraph, ALoopEdgeRemovesTheDriftOfAChain) {
  // Truth: chunks along a circle; the chain of measured edges has a small bias on each link, the
  // loop edge (last -> first) is exact.
  std::mt19937 g(5);
  const int C = 12;
  std::vector<Sim3> truth(C);
  for (int c = 0; c < C; ++c) {
    const double th = 2 * M_PI * c / C;
    truth[c].R = Eigen::AngleAxisd(th, Eigen::Vector3d::UnitY()).toRotationMatrix();
    truth[c].t = Eigen::Vector3d(3 * std::sin(th), 0, 3 * std::cos(th));
    truth[c].s = std::exp(0.2 * std::sin(3 * th));
  }
  Sim3 bias;
  bias.R = Eigen::AngleAxisd(0.01, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  bias.s = 1.01;
  bias.t = Eigen::Vector3d(0.02, 0.01, -0.01);
  std::vector<PoseGraphEdge> edges;
  std::vector<Sim3> chained(C);
  chained[0] = truth[0];  // the gauge: the first chunk is held
  for (int c = 1; c < C; ++c) {
    PoseGraphEdge e;
    e.a = c - 1, e.b = c;
    e.b_to_a = truth[c - 1].Inverse() * truth[c] * bias;
    edges.push_back(e);
    chained[c] = chained[c - 1] * e.b_to_a;
  }
  PoseGraphEdge loop;
  loop.a = C - 1, loop.b = 0;
  loop.b_to_a = truth[C - 1].Inverse() * truth[0];
  loop.robust = true;
  edges.push_back(loop);
  auto centre_error = [&](const std::vector<Sim3>& est) {
    double e = 0;
    for (int c = 0; c < C; ++c) e = std::max(e, (est[c].t - truth[c].t).norm());
    return e;
  };
  const PoseGraphResult r = SolvePoseGraph(chained, edges, {});
  EXPECT_LT(centre_error(r.world_from_chunk), 0.25 * centre_error(chained));
  EXPECT_LT(r.edge_error_after.back(), 0.2 * r.edge_error_before.back());
}

// A long synthetic trajectory written once per program, as frames that load their images lazily.
struct LongScene {
  std::string dir;
  GroundTruth gt;
  std::vector<Frame> frames;
};

LongScene MakeLongScene(const std::string& tag, int n, double arc, Trajectory t = Trajectory::kLoop) {
  LongScene s;
  s.dir = std::string(DAGE_TEST_TMP_DIR) + "/chunks-" + tag;
  if (!std::filesystem::exists(s.dir + "/cameras.json")) WriteSyntheticScene(GenerateSyntheticScene(LongLoop(n, arc, t)), s.dir);
  s.gt = LoadSynthetic(s.dir, false);
  for (size_t i = 0; i < s.gt.size(); ++i) {
    Frame f;
    f.name = s.gt.names[i];
    f.width = s.gt.intrinsics[i].width;
    f.height = s.gt.intrinsics[i].height;
    f.image_path = s.gt.image_paths[i];
    f.from_video = true;
    s.frames.push_back(f);
  }
  return s;
}

// Camera-centre RMSE after the best Sim(3) onto the truth, of the frames of a prediction.
double CentreRmse(const Prediction& p, const GroundTruth& gt) {
  std::vector<Eigen::Vector3d> a, b;
  for (const auto& f : p.frames) {
    if (!f.registered) continue;
    a.push_back(f.pose.t);
    b.push_back(gt.poses[gt.Find(f.name)].t);
  }
  const Sim3 T = Umeyama(a, b, true);
  double e2 = 0;
  for (size_t i = 0; i < a.size(); ++i) e2 += (T(a[i]) - b[i]).squaredNorm();
  return std::sqrt(e2 / std::max<size_t>(1, a.size()));
}

ChunkOptions ChunksOf(int size, int overlap) {
  ChunkOptions o;
  o.size = size;
  o.overlap = overlap;
  return o;
}

struct ChunkedOutcome {
  double rmse = 0, floor = 0;
  nlohmann::json report;
};

ChunkedOutcome RunOnScene(const LongScene& s, const std::string& ws, ChunkOptions o, const GroundTruthCoreNoise& noise = {}, int workers = 1) {
  ChunkedRunSetup setup{ws + "/work", ws + "/out", noise.metric};
  setup.workers = workers;
  setup.threads_each = workers > 1 ? 1 : 0;
  ChunkedOutcome r;
  r.report = RunChunked(s.frames, o, MakeGroundTruthCore(s.dir, noise), setup);
  r.rmse = CentreRmse(ReadPrediction(setup.out_dir), s.gt);
  // The noise floor: each chunk alone against the truth, RMS over chunks.
  double f2 = 0;
  int chunks = 0;
  for (const auto& e : std::filesystem::directory_iterator(setup.work_dir))
    if (e.path().filename().string().rfind("chunk_", 0) == 0) {
      const double c = CentreRmse(ReadPrediction(e.path().string()), s.gt);
      f2 += c * c;
      ++chunks;
    }
  r.floor = std::sqrt(f2 / std::max(1, chunks));
  return r;
}

TEST(ChunkedRun, LoopClosureBringsALongLoopBackToTheChunkNoiseFloor) {
  const LongScene s = MakeLongScene("loop600", 600, 1080);  // three laps of the circle
  test::TempDir with("chunks-with"), without("chunks-without");
  ChunkOptions o = ChunksOf(60, 30);
  const ChunkedOutcome closed = RunOnScene(s, with.path(), o);
  o.loops = false;
  const ChunkedOutcome open = RunOnScene(s, without.path(), o);
  std::printf("600 frames: RMSE with loops %.4f m, without %.4f m, floor %.4f m, loops accepted %d of %zu\n", closed.rmse, open.rmse, closed.floor,
              closed.report["loops_accepted"].get<int>(), closed.report["loops"].size());
  EXPECT_EQ(closed.report["registered"].get<int>(), 600);
  EXPECT_GE(closed.report["loops_accepted"].get<int>(), 3);
  EXPECT_LE(closed.rmse, 1.5 * closed.floor);
  EXPECT_LE(closed.rmse * 3, open.rmse);
}

// The chunks and loop chunks solved several at once (loop chunks ahead of their turn) give the
// decisions and the trajectory of one at a time, to the bit.
TEST(ChunkedRun, SeveralWorkersGiveTheResultOfOne) {
  const LongScene s = MakeLongScene("loop600", 600, 1080);
  test::TempDir one("chunks-one-worker"), three("chunks-three-workers");
  const ChunkOptions o = ChunksOf(60, 30);
  const ChunkedOutcome a = RunOnScene(s, one.path(), o, {}, 1);
  const ChunkedOutcome b = RunOnScene(s, three.path(), o, {}, 3);
  // Everything but the wall times.
  auto decisions = [](nlohmann::json r) {
    r.erase("timing");
    return r;
  };
  EXPECT_EQ(decisions(a.report).dump(1), decisions(b.report).dump(1));
  EXPECT_GE(a.report["loops_accepted"].get<int>(), 3);
  const Prediction pa = ReadPrediction(one / "out"), pb = ReadPrediction(three / "out");
  ASSERT_EQ(pa.frames.size(), pb.frames.size());
  for (size_t i = 0; i < pa.frames.size(); ++i) {
    EXPECT_EQ(pa.frames[i].pose.t, pb.frames[i].pose.t) << pa.frames[i].name;
    EXPECT_EQ(pa.frames[i].pose.R, pb.frames[i].pose.R) << pa.frames[i].name;
  }
}

TEST(ChunkedRun, NoLoopIsAcceptedOnATrajectoryThatNeverComesBack) {
  const LongScene s = MakeLongScene("open300", 300, 270);
  test::TempDir ws("chunks-open");
  ChunkOptions o = ChunksOf(60, 30);
  const ChunkedOutcome r = RunOnScene(s, ws.path(), o);
  EXPECT_EQ(r.report["loops_accepted"].get<int>(), 0) << r.report["loops"].dump(1);
  EXPECT_EQ(r.report["registered"].get<int>(), 300);
}

// A core that cannot solve loop chunks (the two ends too far apart for it, say): every loop is
// rejected with that reason, the chunks are still joined, and a resumed run does not ask the
// core again for a loop chunk it already failed on.
TEST(ChunkedRun, ALoopChunkTheCoreCannotSolveIsARejectedLoopNotAFailedRun) {
  const LongScene s = MakeLongScene("loop600", 600, 1080);
  test::TempDir ws("chunks-loop-fails");
  ChunkOptions o = ChunksOf(60, 30);
  const ChunkSolver truth = MakeGroundTruthCore(s.dir, {});
  int loop_calls = 0;
  const ChunkSolver refusing = [&](const std::vector<Frame>& f, const std::vector<int>& idx, ChunkUnitKind kind, nlohmann::json* r) {
    if (kind == ChunkUnitKind::kLoop) {
      ++loop_calls;
      Fail("", "no initial pair in this loop chunk", "none");
    }
    return truth(f, idx, kind, r);
  };
  ChunkedRunSetup setup{ws / "work", ws / "out", false};
  const nlohmann::json first = RunChunked(s.frames, o, refusing, setup);
  EXPECT_EQ(first["registered"].get<int>(), 600);
  EXPECT_EQ(first["loops_accepted"].get<int>(), 0);
  ASSERT_GT(loop_calls, 0);
  int unsolved = 0;
  for (const auto& l : first["loops"])
    if (l.value("reason", "").find("could not solve the loop chunk") != std::string::npos) ++unsolved;
  EXPECT_EQ(unsolved, loop_calls);
  std::filesystem::remove_all(ws / "out");
  const int calls_first = loop_calls;
  const nlohmann::json second = RunChunked(s.frames, o, refusing, setup);
  EXPECT_EQ(loop_calls, calls_first) << "a resumed run solved a failed loop chunk again";
  EXPECT_EQ(second["loops"].size(), first["loops"].size());
}

TEST(ChunkedRun, AMetricCoreIsJoinedBySe3AndAResumedRunReusesEveryChunk) {
  const LongScene s = MakeLongScene("metric150", 150, 200);
  test::TempDir ws("chunks-metric");
  ChunkOptions o = ChunksOf(40, 15);
  GroundTruthCoreNoise noise;
  noise.metric = true;
  const ChunkedOutcome first = RunOnScene(s, ws.path(), o, noise);
  EXPECT_EQ(first.report["alignment"], "SE(3)");
  for (const auto& t : first.report["timing"]["chunks"]) EXPECT_FALSE(t["reused"].get<bool>());
  for (const auto& c : first.report["chunks"]) {
    if (c.contains("fit_to_previous")) EXPECT_DOUBLE_EQ(c["fit_to_previous"]["scale"].get<double>(), 1.0);
  }
  const Prediction p1 = ReadPrediction(ws / "out");
  std::filesystem::remove_all(ws / "out");
  const ChunkedOutcome second = RunOnScene(s, ws.path(), o, noise);
  for (const auto& t : second.report["timing"]["chunks"]) EXPECT_TRUE(t["reused"].get<bool>());
  EXPECT_EQ(second.report["timing"]["chunks"].size(), first.report["chunks"].size());
  const Prediction p2 = ReadPrediction(ws / "out");
  ASSERT_EQ(p1.frames.size(), p2.frames.size());
  for (size_t i = 0; i < p1.frames.size(); ++i) EXPECT_LT((p1.frames[i].pose.t - p2.frames[i].pose.t).norm(), 1e-12);
  EXPECT_LE(first.rmse, 2.0 * first.floor);
}

}  // namespace
}  // namespace dage

namespace dage {
namespace {

// The classical core through the whole pipeline in chunks (sparse and dense), on a synthetic
// orbit with the camera known: every frame registered, poses close to one pass, fuse/export/eval run on the result,
// the chunk graph in core/report.json, and the chunks' scratch gone once the stage is done.
TEST(ChunkedPipeline, TheClassicalCoreInChunksRunsEveryStageOnTheJoinedResult) {
  const std::string dir = test::CachedSceneDir(320, 240, 24);
  test::TempDir t("chunks-pipeline");
  std::string out;
  const int rc = test::RunDage("reconstruct " + dir + "/images -o " + (t / "ws") + " --gt " + dir +
                                   " --chunk 10 --overlap 4 --mesh none --format colmap-txt --PatchMatch.scale 0.5 --intrinsics 262.5,262.5,159.5,119.5",
                               &out);
  ASSERT_EQ(rc, 0) << out;
  const auto rep = ReadJsonFile(t / "ws/core/report.json");
  ASSERT_TRUE(rep["chunked"].get<bool>());
  EXPECT_EQ(rep["chunk_graph"]["chunks"].size(), 4u);
  const auto s = ReadJsonFile(t / "ws/eval/summary.json");
  std::printf("classical in chunks: registered %d, ATE RMSE / extent %.5f\n", s["poses"]["registered"].get<int>(),
              s["poses"]["ate_rmse_rel_extent"].get<double>());
  EXPECT_EQ(s["poses"]["registered"].get<int>(), 24);
  // One pass gives about 0.02 % here; chunks of 10 frames cannot see as far (0.07 % measured).
  EXPECT_LT(s["poses"]["ate_rmse_rel_extent"].get<double>(), 0.0015);
  EXPECT_EQ(s["chunks"]["chunks"].get<int>(), 4);
  const std::string html = ReadFile(t / "ws/eval/report.html");
  EXPECT_NE(html.find("Trajectory by chunk"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(t / "ws/core.work"));
  EXPECT_TRUE(std::filesystem::exists(t / "ws/export/sparse_txt/0/points3D.txt"));
}

}  // namespace
}  // namespace dage
