// Speed and memory of the classical core and of fuse + mesh (Google Benchmark).
//   ./build/bench/pipeline_bench --benchmark_filter=Sparse     (needs ../shared/datasets)
//   ./build/bench/pipeline_bench --benchmark_filter=PatchMatch
//   ./build/bench/pipeline_bench --benchmark_filter=FuseMesh
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "datasets/loaders.h"
#include "datasets/synthetic_scene.h"
#include "stages/core/classical/classical_core.h"
#include "stages/core/classical/patch_match.h"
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

// PatchMatch stereo per 640x480 frame (ground-truth poses, 8 frames).
static void BM_PatchMatchPerFrame(benchmark::State& state) {
  const auto& sc = Scene();
  const auto frames = Frames(sc.images);
  Prediction base;
  for (size_t i = 0; i < sc.images.size(); ++i) {
    FramePrediction f;
    f.name = frames[i].name;
    f.registered = true;
    f.intrinsics = sc.intrinsics;
    f.pose = sc.poses[i];
    base.frames.push_back(f);
  }
  PatchMatchOptions opt;
  for (auto _ : state) {
    Prediction p = base;
    RunPatchMatch(frames, opt, p);
  }
  state.counters["seconds_per_frame"] = benchmark::Counter(double(sc.images.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["peak_rss_GiB"] = PeakRssGiB();
}
BENCHMARK(BM_PatchMatchPerFrame)->Unit(benchmark::kSecond)->Iterations(1);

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

BENCHMARK_MAIN();
