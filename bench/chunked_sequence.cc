// Chunked reconstruction on a long synthetic loop (three laps) answered by the ground-truth test
// core: time and peak memory of the chunked run for one frame count (run once per count, so each
// process's peak is its own), and the pose error with and without loop closure.
//   ./build/bench/chunked_sequence --frames 1000 [--chunk 60 --overlap 30]
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "datasets/synthetic_scene.h"
#include "export/prediction_io.h"
#include "fusion/alignment.h"
#include "stages/core/chunks/chunked_run.h"
#include "tests/ground_truth_core.h"

using namespace dage;

static double PeakRssMiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

static double CentreRmse(const Prediction& p, const GroundTruth& gt) {
  std::vector<Eigen::Vector3d> a, b;
  for (const auto& f : p.frames)
    if (f.registered) a.push_back(f.pose.t), b.push_back(gt.poses[gt.Find(f.name)].t);
  const Sim3 T = Umeyama(a, b, true);
  double e2 = 0;
  for (size_t i = 0; i < a.size(); ++i) e2 += (T(a[i]) - b[i]).squaredNorm();
  return std::sqrt(e2 / std::max<size_t>(1, a.size()));
}

int main(int argc, char** argv) {
  if (argc == 4 && !std::strcmp(argv[1], "--render")) {
    WriteSyntheticScene(GenerateSyntheticScene(LongLoop(std::atoi(argv[3]), 1080)), argv[2]);
    return 0;
  }
  int frames = 250, chunk = 60, overlap = 30;
  bool loops = true;
  std::string root = "/tmp/dage-chunked-bench";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--frames")) frames = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--chunk")) chunk = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--overlap")) overlap = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--loops")) loops = std::atoi(argv[i + 1]) != 0;
    if (!std::strcmp(argv[i], "--root")) root = argv[i + 1];
  }
  const std::string scene = root + "/scene-" + std::to_string(frames);
  if (!std::filesystem::exists(scene + "/cameras.json")) {
    // Rendered in a child process so this one's peak memory is the chunked run's alone.
    const std::string cmd = std::string(argv[0]) + " --render " + scene + " " + std::to_string(frames);
    if (std::system(cmd.c_str()) != 0) return 1;
  }
  const GroundTruth gt = LoadSynthetic(scene, false);
  std::vector<Frame> fr;
  for (size_t i = 0; i < gt.size(); ++i) {
    Frame f;
    f.name = gt.names[i];
    f.width = gt.intrinsics[i].width, f.height = gt.intrinsics[i].height;
    f.image_path = gt.image_paths[i];
    fr.push_back(f);
  }
  const double rss0 = PeakRssMiB();
  const std::string ws = root + "/run-" + std::to_string(frames) + (loops ? "-loops" : "-open");
  std::filesystem::remove_all(ws);
  ChunkOptions o;
  o.size = chunk;
  o.overlap = overlap;
  o.loops = loops;
  const auto t0 = std::chrono::steady_clock::now();
  const auto rep = RunChunked(fr, o, MakeGroundTruthCore(scene, {}), {ws + "/work", ws + "/out", false});
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double peak = PeakRssMiB();  // before the prediction is read back for scoring
  const double rmse = CentreRmse(ReadPrediction(ws + "/out"), gt);
  std::printf("frames %d  chunks %zu  loops %s  accepted %d/%zu  seconds %.1f  (%.1f ms/frame)  peak RSS %.0f MiB (before the run %.0f)  centre RMSE %.4f m\n",
              frames, rep["chunks"].size(), loops ? "on" : "off", rep["loops_accepted"].get<int>(), rep["loops"].size(), secs, 1000 * secs / frames,
              peak, rss0, rmse);
  return 0;
}
