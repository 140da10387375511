// The DAGE network at the full official size with seeded random weights, fp32 on the CPU:
// seconds per frame of the LR stream, the HR stream (encoder + adapter) and the heads (neck,
// points, mask), peak memory, and achieved GFLOP/s against a plain GEMM of the same shape.
//   ./build/bench/dage_net_bench                                   (all four configurations)
//   ./build/bench/dage_net_bench --benchmark_filter='Forward/4/1200/'   (the three variants below)
// Variants, side by side in one run (the last argument): 0 = libtorch's allocator and its BLAS
// products, 1 = the reusing allocator with libtorch's products, 2 = the reusing allocator with
// oneDNN's products (gemm.h), which is what `dage` runs.
// Runs on every CPU of the process (as `dage` does; libtorch's own default is 1 thread on CPUs
// its detection does not know). Peak memory is the process's high-water mark, reset before each configuration
// (/proc/self/clear_refs), so configurations may run in one process. Each configuration also
// reports the GFLOP/s of a plain product of its shape measured just before it
// (GFLOPs_gemm_reference) and, where ../shared/dage/README.md has one, the official code's figure
// (huge pages) and our ratio to it.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "stages/core/dage/dage_model.h"
#include "base/threads.h"
#include "stages/core/dage/gemm.h"
#include "stages/core/dage/preprocess.h"
#include "stages/core/dage/reusing_allocator.h"

using namespace dage::net;

namespace {

double PeakRssGiB() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / (1024.0 * 1024.0);
  return 0;
}
void ResetPeakRss() { std::ofstream("/proc/self/clear_refs") << "5"; }

// FLOPs (2 per multiply-add) of the matrix products and convolutions, from the config.
struct Flops {
  double lr = 0, hr = 0, heads = 0;
};
double Block(double T, double C, double M, double ratio) { return 2 * T * C * C * (4 + 2 * ratio) + 4 * T * M * C; }
Flops EstimateFlops(const NetConfig& c, int N, int h, int w, int H, int W) {
  Flops f;
  const double t_lr = 1 + c.lr_encoder.num_register_tokens + h * w, C = c.lr_encoder.embed_dim;
  f.lr += c.lr_encoder.depth * Block(t_lr, C, t_lr, c.lr_encoder.mlp_ratio) + 2.0 * h * w * C * 3 * 14 * 14;
  const double t_dec = c.decoder.num_register_tokens + h * w, D = c.decoder.embed_dim;
  for (int i = 0; i < c.decoder.depth; ++i) f.lr += Block(t_dec, D, i % 2 ? N * t_dec : t_dec, c.decoder.mlp_ratio);
  f.lr += 2 * t_dec * c.camera.in_dim * c.camera.embed_dim + c.camera.depth * Block(t_dec, c.camera.embed_dim, t_dec, c.camera.mlp_ratio);
  const double t_hr = 1 + H * W, E = c.hr_encoder.embed_dim;
  const int hr_depth = c.hr_encoder.taps.back() + 1;
  f.hr += hr_depth * Block(t_hr, E, t_hr, c.hr_encoder.mlp_ratio) + 2.0 * H * W * E * 3 * 14 * 14;
  f.hr += c.hr_encoder.taps.size() * 2.0 * H * W * E * c.hr_encoder.dim_out;
  const auto& a = c.adapter;
  const double A = a.embed_dim, HW = H * W;
  f.hr += 2 * HW * a.hidden_in_dim * A + 2 * t_dec * a.context_in_dim * A + 2 * HW * A * a.out_dim;
  for (int i = 0; i < a.depth; ++i) f.hr += Block(HW, A, HW, a.mlp_ratio) + 2 * HW * A * A * 2 + 2 * t_dec * A * A * 2 + 4 * HW * t_dec * A;
  auto stack = [&](const ConvStackConfig& s) {
    double x = 0;
    for (size_t l = 0; l < s.dim_res_blocks.size(); ++l) {
      const double px = HW * double(1 << (2 * l)), d = s.dim_res_blocks[l];
      if (s.dim_in[l]) x += 2 * px * s.dim_in[l] * d;
      x += s.num_res_blocks[l] * 2 * (2 * px * d * d * 9);
      if (s.dim_out[l]) x += 2 * px * d * s.dim_out[l];
      if (l + 1 < s.dim_res_blocks.size()) {
        const double d2 = s.dim_res_blocks[l + 1], px2 = px * 4;
        x += (s.resamplers[l] == "conv_transpose" ? 2 * px * d * d2 * 4 + 2 * px2 * d2 * d2 * 9 : 2 * px2 * d * d2 * 9);
      }
    }
    return x;
  };
  f.heads = stack(c.neck) + stack(c.points_head) + stack(c.mask_head);
  return f;
}

std::string ConfigPath() { return std::string(DAGE_BENCH_SHARED_DIR) + "/dage/tiny-config.json"; }

// The official code's CPU figures, read from the table of ../shared/dage/README.md
// ("| frames | HR tokens | forward, default allocator | forward, huge pages | GFLOP | peak RSS |").
struct OfficialFigure {
  int frames = 0, tokens = 0;
  double huge_pages_s = 0, peak_gib = 0;
};
std::vector<OfficialFigure> OfficialFigures() {
  std::vector<OfficialFigure> out;
  std::ifstream in(std::string(DAGE_BENCH_SHARED_DIR) + "/dage/README.md");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("| ", 0) != 0) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line.substr(1));
    for (std::string c; std::getline(ss, c, '|');) cells.push_back(c);
    if (cells.size() < 6) continue;
    OfficialFigure f;
    if (std::sscanf(cells[0].c_str(), "%d", &f.frames) != 1 || std::sscanf(cells[1].c_str(), "%d", &f.tokens) != 1) continue;
    std::sscanf(cells[3].c_str(), "%lf", &f.huge_pages_s);
    std::sscanf(cells[5].c_str(), "%lf", &f.peak_gib);
    if (f.huge_pages_s > 0) out.push_back(f);
  }
  return out;
}
// The official figure at these tokens and the largest frame count up to N (its table stops at 4).
std::optional<OfficialFigure> OfficialFor(int N, int tokens) {
  std::optional<OfficialFigure> best;
  for (const auto& f : OfficialFigures())
    if (f.tokens == tokens && f.frames <= N && (!best || f.frames > best->frames)) best = f;
  return best;
}

// GFLOP/s of the (tokens, 1024) x (1024, 4096) product (the MLP's first layer) through the
// backend the variant uses, measured right before the forward: a slow machine shows here too.
double ReferenceGemmGflops(int64_t tokens) {
  const at::Tensor a = at::randn({tokens, 1024}), w = at::randn({4096, 1024}), none;
  double best = 1e30;
  for (int i = 0; i < 5; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(LinearProduct(a, w, none));
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return 2.0 * tokens * 1024 * 4096 / best / 1e9;
}

DageModel& FullModel() {
  static std::unique_ptr<DageModel> model;
  if (!model) model = std::make_unique<DageModel>(LoadNetConfig(ConfigPath(), "full"), ParamStore::Random(1234));
  return *model;
}

// 640x480 frames (the 7-Scenes size): LR 252x182, HR grid from the token budget.
void BM_DageForward(benchmark::State& state) {
  const int N = int(state.range(0)), budget = int(state.range(1));
  const int variant = int(state.range(2));
  const bool reuse = variant >= 1;
  SetGemmBackend(variant >= 2 ? GemmBackend::kOneDnn : GemmBackend::kLibtorch);
  DageModel& m = FullModel();
  const StreamSizes sz = ComputeStreamSizes(640, 480, budget);
  at::Tensor lr = at::randint(0, 256, {N, sz.lr_height, sz.lr_width, 3}, at::kByte);
  at::Tensor hr = at::randint(0, 256, {N, sz.hr_height(), sz.hr_width(), 3}, at::kByte);
  const double gemm_gflops = ReferenceGemmGflops(1 + sz.hr_rows * sz.hr_cols);
  ResetPeakRss();
  StageTimes t;
  for (auto _ : state) {
    std::optional<ScopedReusingAllocator> scope;
    if (reuse) scope.emplace();
    m.Run(lr, hr, sz.hr_rows * sz.hr_cols, nullptr, {}, &t);
  }
  SetGemmBackend(GemmBackend::kOneDnn);
  state.counters["reusing_allocator"] = reuse;
  state.counters["GFLOPs_gemm_reference"] = gemm_gflops;
  state.counters["onednn_products"] = variant >= 2;
  const double iters = double(state.iterations());
  const Flops f = EstimateFlops(m.config(), N, sz.lr_height / 14, sz.lr_width / 14, sz.hr_rows, sz.hr_cols);
  state.counters["s_per_frame_lr"] = t.lr_stream / iters / N;
  state.counters["s_per_frame_hr"] = t.hr_stream / iters / N;
  state.counters["s_per_frame_heads"] = t.heads / iters / N;
  const double total = (t.lr_stream + t.hr_stream + t.heads + t.metric + t.post) / iters / N;
  state.counters["s_per_frame_total"] = total;
  state.counters["hr_tokens"] = sz.hr_rows * sz.hr_cols;
  state.counters["GFLOP_per_frame"] = (f.lr + f.hr + f.heads) / 1e9;
  state.counters["GFLOPs_lr"] = f.lr * N / (t.lr_stream / iters) / 1e9;
  state.counters["GFLOPs_hr"] = f.hr * N / (t.hr_stream / iters) / 1e9;
  state.counters["GFLOPs_heads"] = f.heads * N / (t.heads / iters) / 1e9;
  const double peak_gib = PeakRssGiB();
  state.counters["peak_rss_GiB"] = peak_gib;
  if (const auto off = OfficialFor(N, sz.hr_rows * sz.hr_cols)) {
    state.counters["official_frames"] = off->frames;
    state.counters["official_s_per_frame"] = off->huge_pages_s / off->frames;
    state.counters["official_peak_rss_GiB"] = off->peak_gib;
    state.counters["ratio_to_official_time"] = total / (off->huge_pages_s / off->frames);
    if (off->frames == N) state.counters["ratio_to_official_peak"] = peak_gib / off->peak_gib;
  }
}
BENCHMARK(BM_DageForward)
    ->ArgsProduct({{4, 8}, {1200, 3600}, {0, 1, 2}})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

// The reference: one (M, 1024) x (1024, 4096) GEMM, the shape of the MLP's first layer, into a
// preallocated output and allocating its output (libtorch's BLAS), and through LinearProduct
// (oneDNN, allocating its output as the network does).
void BM_Gemm(benchmark::State& state) {
  const int64_t M = state.range(0);
  const at::Tensor a = at::randn({M, 1024}), b = at::randn({1024, 4096});
  const at::Tensor w = b.t().contiguous(), none;
  at::Tensor out = at::empty({M, 4096});
  const int mode = int(state.range(1));  // 1 = preallocated, 0 = allocating, 2 = oneDNN
  for (auto _ : state) {
    if (mode == 1)
      at::mm_out(out, a, b);
    else if (mode == 0)
      benchmark::DoNotOptimize(at::mm(a, b));
    else
      benchmark::DoNotOptimize(LinearProduct(a, w, none));
  }
  state.counters["GFLOPs"] = benchmark::Counter(2.0 * M * 1024 * 4096 / 1e9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Gemm)->ArgsProduct({{1201, 3520}, {1, 0, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  at::set_num_threads(dage::UsableCpuCount());
  benchmark::AddCustomContext("threads", std::to_string(at::get_num_threads()));
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
