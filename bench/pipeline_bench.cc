// Speed and memory of the classical core and of fuse + mesh (Google Benchmark).
//   ./build/bench/pipeline_bench --benchmark_filter=Sparse     (needs ../shared/datasets)
//   ./build/bench/pipeline_bench --benchmark_filter=GivenIntrinsics
//   ./build/bench/pipeline_bench --benchmark_filter=PatchMatch
//   ./build/bench/pipeline_bench --benchmark_filter=FuseMesh
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cstdlib>
#include <random>
#include <spdlog/spdlog.h>

#include "datasets/intrinsics_spec.h"
#include "datasets/loaders.h"
#include "datasets/synthetic_scene.h"
#include "stages/core/classical/classical_core.h"
#include "stages/core/classical/patch_match.h"
#include "stages/eval/metrics.h"
#include "stages/fuse/fuse.h"
#include "stages/mesh/mesh.h"

using namespace dage;

namespace {
double PeakRssGiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / (1024.0 * 1024.0);
}

std::vector<Frame> Frames(const std::vector<cv::Mat>& imgs) {
  std::vector<Frame> out;
  for (size_t i = 0; i < imgs.size(); ++i) {
    Frame f;
    f.name = std::to_string(i) + ".png";
    f.image = imgs[i];
    f.width = imgs[i].cols;
    f.height = imgs[i].rows;
    out.push_back(f);
  }
  return out;
}

const SyntheticScene& Scene() {
  static SyntheticScene sc = [] {
    SyntheticOptions o;
    o.num_frames = 8;
    return GenerateSyntheticScene(o);
  }();
  return sc;
}
}  // namespace

// The sparse part (features, matching, SfM) on the 16 Temple photos; COLMAP 3.8 takes ~13 s.
static void BM_ClassicalSparseTemple(benchmark::State& state) {
  const std::string dir = std::string(DAGE_BENCH_SHARED_DIR) + "/datasets/templeSparseRing";
  if (!std::filesystem::exists(dir)) {
    state.SkipWithError("../shared/datasets/templeSparseRing absent");
    return;
  }
  const GroundTruth gt = LoadGroundTruth(dir);
  std::vector<cv::Mat> imgs;
  for (const auto& p : gt.image_paths) {
    cv::Mat m = cv::imread(p);
    cv::cvtColor(m, m, cv::COLOR_BGR2RGB);
    imgs.push_back(m);
  }
  const auto frames = Frames(imgs);
  ClassicalOptions opt;
  opt.dense = false;
  for (auto _ : state) {
    ClassicalReport rep;
    RunClassicalCore(frames, opt, nullptr, &rep);
    state.counters["registered"] = rep.registered;
  }
  state.counters["peak_rss_GiB"] = PeakRssGiB();
}
BENCHMARK(BM_ClassicalSparseTemple)->Unit(benchmark::kSecond)->Iterations(1);

// The sparse part on 50 frames of 7-Scenes (every 4th) with the camera given: every bundle
// adjustment holds the intrinsics, the case of a calibrated rig or a chunk of a video.
static void BM_ClassicalSparseGivenIntrinsics(benchmark::State& state) {
  const std::string dir = std::string(DAGE_BENCH_SHARED_DIR) + "/datasets/7scenes-seq";
  if (!std::filesystem::exists(dir)) {
    state.SkipWithError("../shared/datasets/7scenes-seq absent");
    return;
  }
  SelectOptions sel;
  sel.every = 4;
  sel.with_depth = false;
  const GroundTruth gt = Load7Scenes(dir, sel);
  std::vector<cv::Mat> imgs;
  for (const auto& p : gt.image_paths) {
    cv::Mat m = cv::imread(p);
    cv::cvtColor(m, m, cv::COLOR_BGR2RGB);
    imgs.push_back(m);
  }
  std::vector<Frame> frames = Frames(imgs);
  for (size_t i = 0; i < frames.size(); ++i) frames[i].name = gt.names[i];
  ClassicalOptions opt;
  opt.dense = false;
  const KnownIntrinsics known = KnownIntrinsics::Shared(gt.intrinsics[0]);
  for (auto _ : state) {
    ClassicalReport rep;
    const Prediction p = RunClassicalCore(frames, opt, &known, &rep);
    state.counters["registered"] = rep.registered;
    state.counters["seconds_sparse"] = rep.seconds_sparse;
    std::vector<Pose> est, ref;
    for (size_t i = 0; i < p.frames.size(); ++i)
      if (p.frames[i].registered) est.push_back(p.frames[i].pose), ref.push_back(gt.poses[i]);
    state.counters["ate_cm"] = 100.0 * EvaluateTrajectory(est, ref, true).ate_rmse;
  }
}
BENCHMARK(BM_ClassicalSparseGivenIntrinsics)->Unit(benchmark::kSecond)->Iterations(1);

// PatchMatch stereo per 640x480 frame with ground-truth poses and intrinsics, and its depth
// accuracy against the ground-truth depth (median-scaled AbsRel over the pixels both have;
// coverage = share of ground-truth-valid pixels with a depth). Arg 0: the synthetic scene
// (8 frames); Arg 1: 8 frames of 7-Scenes (every 4th, needs ../shared/datasets).
namespace {
struct PatchMatchCase {
  std::vector<Frame> frames;
  Prediction base;
  std::vector<cv::Mat> gt_depth;
};

// 300 sparse points per frame from the ground-truth depth, one observation each (what SfM gives
// PatchMatch: a depth range and seeds; source views are then picked by camera proximity).
void AddSparsePointsFromDepth(PatchMatchCase& c, std::mt19937& rng) {
  for (size_t i = 0; i < c.gt_depth.size(); ++i) {
    const cv::Mat& d = c.gt_depth[i];
    const Intrinsics k = c.base.frames[i].intrinsics.At(d.cols, d.rows);
    for (int n = 0; n < 300; ++n) {
      const int x = int(rng() % unsigned(d.cols)), y = int(rng() % unsigned(d.rows));
      const float z = d.at<float>(y, x);
      if (!(z > 0)) continue;
      const Eigen::Vector3d xc((x - k.cx) / k.fx * z, (y - k.cy) / k.fy * z, z);
      SparsePoint sp;
      sp.xyz = c.base.frames[i].pose.R * xc + c.base.frames[i].pose.t;
      sp.track.push_back({int(i), -1});
      c.base.sparse.points.push_back(sp);
    }
  }
}

PatchMatchCase MakePatchMatchCase(int which) {
  PatchMatchCase c;
  std::vector<cv::Mat> images;
  std::vector<Pose> poses;
  std::vector<Intrinsics> intr;
  if (which == 0) {
    const auto& sc = Scene();
    images = sc.images;
    poses = sc.poses;
    intr.assign(images.size(), sc.intrinsics);
    c.gt_depth = sc.depth;
  } else {
    SelectOptions sel;
    sel.every = 4;
    sel.last = 28;
    const GroundTruth gt = Load7Scenes(std::string(DAGE_BENCH_SHARED_DIR) + "/datasets/7scenes-seq", sel);
    for (size_t i = 0; i < gt.size(); ++i) {
      cv::Mat bgr = cv::imread(gt.image_paths[i], cv::IMREAD_COLOR), rgb;
      cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
      images.push_back(rgb);
    }
    poses = gt.poses;
    intr = gt.intrinsics;
    c.gt_depth = gt.depth;
  }
  c.frames = Frames(images);
  for (size_t i = 0; i < images.size(); ++i) {
    FramePrediction f;
    f.name = c.frames[i].name;
    f.registered = true;
    f.intrinsics = intr[i];
    f.pose = poses[i];
    c.base.frames.push_back(f);
  }
  std::mt19937 rng(3);
  AddSparsePointsFromDepth(c, rng);
  return c;
}
}  // namespace

static void BM_PatchMatchPerFrame(benchmark::State& state) {
  const int which = int(state.range(0));
  if (which == 1 && !std::filesystem::exists(std::string(DAGE_BENCH_SHARED_DIR) + "/datasets/7scenes-seq")) {
    state.SkipWithError("../shared/datasets/7scenes-seq is absent");
    return;
  }
  const PatchMatchCase c = MakePatchMatchCase(which);
  PatchMatchOptions opt;
  Prediction p;
  for (auto _ : state) {
    p = c.base;
    RunPatchMatch(c.frames, opt, p);
  }
  std::vector<cv::Mat> pred, gt;
  for (size_t i = 0; i < p.frames.size(); ++i) {
    cv::Mat z(p.frames[i].points.size(), CV_32F);
    cv::extractChannel(p.frames[i].points, z, 2);
    cv::Mat g = c.gt_depth[i];
    if (g.size() != z.size()) cv::resize(g, g, z.size(), 0, 0, cv::INTER_NEAREST);
    pred.push_back(z);
    gt.push_back(g);
  }
  const DepthMetrics m = EvaluateDepth(pred, gt, false, 1.25);
  state.counters["seconds_per_frame"] = benchmark::Counter(double(c.frames.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["abs_rel"] = m.abs_rel;
  state.counters["coverage"] = m.coverage;
  state.counters["peak_rss_GiB"] = PeakRssGiB();
}
BENCHMARK(BM_PatchMatchPerFrame)->Arg(0)->Arg(1)->Unit(benchmark::kSecond)->Iterations(1);

// PatchMatch with and without a depth prior (synthetic scene, 8 frames; Arg 0: prior off/on,
// Arg 1: photometric iterations at the coarsest level). The prior is the ground-truth depth with
// 10 % multiplicative Gaussian noise per pixel, times a random global scale; the sparse points
// (from the ground truth, as SfM would give) align it and seed both runs alike.
#ifdef DAGE_PATCH_MATCH_DEPTH_PRIORS  // absent before priors existed (bench/side_by_side.sh)
static void BM_PatchMatchPrior(benchmark::State& state) {
  const bool with_prior = state.range(0) != 0;
  PatchMatchCase c = MakePatchMatchCase(0);
  const auto& sc = Scene();
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.f, 0.1f);
  std::uniform_real_distribution<float> global(0.2f, 5.f);
  const float prior_scale = global(rng);
  std::vector<cv::Mat> priors;
  for (size_t i = 0; i < sc.depth.size(); ++i) {
    cv::Mat d = sc.depth[i].clone();
    for (int y = 0; y < d.rows; ++y)
      for (int x = 0; x < d.cols; ++x) d.at<float>(y, x) *= prior_scale * std::clamp(1.f + noise(rng), 0.5f, 1.5f);
    priors.push_back(d);
  }
  PatchMatchOptions opt;
  opt.iterations = int(state.range(1));
  Prediction p;
  for (auto _ : state) {
    p = c.base;
    RunPatchMatch(c.frames, opt, p, with_prior ? priors : std::vector<cv::Mat>{});
  }
  std::vector<cv::Mat> pred;
  for (const auto& f : p.frames) {
    cv::Mat z;
    cv::extractChannel(f.points, z, 2);
    pred.push_back(z);
  }
  const DepthMetrics m = EvaluateDepth(pred, c.gt_depth, false, 1.25);
  state.counters["seconds_per_frame"] = benchmark::Counter(double(c.frames.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["abs_rel"] = m.abs_rel;
  state.counters["coverage"] = m.coverage;
}
BENCHMARK(BM_PatchMatchPrior)->ArgsProduct({{0, 1}, {1, 2, 4}})->Unit(benchmark::kSecond)->Iterations(1);
#endif

// Fuse + Poisson mesh on N million input points (synthetic pointmaps, replicated frames).
static void BM_FuseMesh(benchmark::State& state) {
  const size_t target = size_t(state.range(0)) * 1000000;
  const auto& sc = Scene();
  Prediction p;
  p.scale_is_metric = true;
  std::mt19937 rng(1);
  std::normal_distribution<float> N(0, 1);
  size_t total = 0;
  for (size_t k = 0; total < target; ++k) {
    const size_t i = k % sc.images.size();
    FramePrediction f;
    f.name = std::to_string(k);
    f.registered = true;
    f.intrinsics = sc.intrinsics;
    f.pose = sc.poses[i];
    const cv::Mat& d = sc.depth[i];
    f.points = cv::Mat(d.size(), CV_32FC3);
    f.confidence = cv::Mat(d.size(), CV_32F, cv::Scalar(1));
    for (int y = 0; y < d.rows; ++y)
      for (int x = 0; x < d.cols; ++x) {
        const float z = d.at<float>(y, x) * (1.f + 0.001f * N(rng));
        f.points.at<cv::Vec3f>(y, x) = cv::Vec3f(float((x - sc.intrinsics.cx) / sc.intrinsics.fx * z), float((y - sc.intrinsics.cy) / sc.intrinsics.fy * z), z);
      }
    total += size_t(d.total());
    p.frames.push_back(std::move(f));
  }
  FuseOptions fo;
  MeshOptions mo;
  for (auto _ : state) {
    Prediction q = p;
    const auto t0 = std::chrono::steady_clock::now();
    const PointCloud cloud = FusePrediction({}, q, fo, nullptr);
    const auto t1 = std::chrono::steady_clock::now();
    const TriangleMesh mesh = ReconstructSurface(cloud, mo, nullptr);
    const auto t2 = std::chrono::steady_clock::now();
    // Separately: fuse sees all N points; the mesher sees the voxel-filtered cloud, whose size
    // is bounded by the surface area over the voxel size, not by N.
    state.counters["fuse_s"] = std::chrono::duration<double>(t1 - t0).count();
    state.counters["mesh_s"] = std::chrono::duration<double>(t2 - t1).count();
    state.counters["fused_points"] = double(cloud.size());
    state.counters["faces"] = double(mesh.faces.size());
  }
  state.counters["input_points"] = double(total);
  state.counters["peak_rss_GiB"] = PeakRssGiB();
}
BENCHMARK(BM_FuseMesh)->Arg(1)->Arg(3)->Arg(10)->Unit(benchmark::kSecond)->Iterations(1);

// DAGE_BENCH_LOG=debug prints the stages' own timing lines (PatchMatch's per-pass seconds).
int main(int argc, char** argv) {
  if (const char* level = std::getenv("DAGE_BENCH_LOG")) spdlog::set_level(spdlog::level::from_str(level));
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
