// Registration as texture weakens: 12 views on a ring (30 degree steps) around the synthetic
// room's objects, rendered at decreasing texture strength, reconstructed (sparse, focal unknown)
// by the classical core and by COLMAP 3.8 with its defaults (feature_extractor, exhaustive_matcher,
// mapper; CPU), both scored against the exact poses: frames registered, camera-centre RMSE after
// Sim(3) as a share of the ring radius, rotation error, seconds. Prints a Markdown table.
//
//   build/bench/texture_ring [--out DIR] [--strengths 1,0.5,...] [--no-colmap]
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "base/error.h"
#include "bench/colmap_run.h"
#include "bench/pose_score.h"
#include "datasets/loaders.h"
#include "datasets/synthetic_scene.h"
#include "stages/core/classical/classical_core.h"
#include "stages/eval/metrics.h"

namespace fs = std::filesystem;
using namespace dage;

namespace {

struct Score : bench::PoseScore {
  double seconds = 0;
  std::string note;
};

double RingRadius(const std::vector<Pose>& poses) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : poses) c += p.t / double(poses.size());
  double r = 0;
  for (const auto& p : poses) r += (p.t - c).norm() / double(poses.size());
  return r;
}

// Scores estimated poses (by frame name: NNNNN.png) against the scene's.
Score ScorePoses(const std::vector<std::string>& names, const std::vector<Pose>& est, const SyntheticScene& sc) {
  const bench::PoseScore p =
      bench::ScoreByName(names, est, sc.poses, [](const std::string& name) { return std::atoi(fs::path(name).stem().string().c_str()); }, RingRadius(sc.poses));
  Score s;
  static_cast<bench::PoseScore&>(s) = p;
  return s;
}

Score RunDage(const SyntheticScene& sc) {
  std::vector<Frame> frames;
  for (size_t i = 0; i < sc.images.size(); ++i) {
    Frame f;
    char name[32];
    std::snprintf(name, sizeof name, "%05zu.png", i);
    f.name = name;
    f.image = sc.images[i];
    f.width = f.image.cols;
    f.height = f.image.rows;
    frames.push_back(f);
  }
  ClassicalOptions opt;
  opt.dense = false;
  const auto t0 = std::chrono::steady_clock::now();
  Score s;
  try {
    const Prediction p = RunClassicalCore(frames, opt, nullptr, nullptr);
    std::vector<std::string> names;
    std::vector<Pose> poses;
    bench::RegisteredPoses(p, &names, &poses);
    s = ScorePoses(names, poses, sc);
  } catch (const Error& e) {
    s.note = e.what();
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

Score RunColmap(const std::string& scene_dir, const SyntheticScene& sc) {
  const bench::ColmapSparseRun run = bench::RunColmapSparse(scene_dir + "/images", scene_dir + "/colmap", "--ImageReader.single_camera 1");
  Score s;
  s.seconds = run.seconds;
  s.note = "no model";
  if (run.model_dir.empty()) return s;
  const GroundTruth m = LoadColmapModel(run.model_dir);
  s = ScorePoses(m.names, m.poses, sc);
  s.seconds = run.seconds;
  return s;
}

std::string Cell(const Score& s) {
  char b[160];
  if (s.centre_rmse_rel < 0) std::snprintf(b, sizeof b, "%d/12 | - | - | %.0f s", s.registered, s.seconds);
  else std::snprintf(b, sizeof b, "%d/12 | %.2f %% | %.2f | %.0f s", s.registered, 100 * s.centre_rmse_rel, s.rotation_deg, s.seconds);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "build/bench-texture-ring";
  std::vector<double> strengths = {1.0, 0.5, 0.25, 0.12, 0.06, 0.03};
  bool colmap = true;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--out" && a + 1 < argc) out = argv[++a];
    else if (arg == "--no-colmap") colmap = false;
    else if (arg == "--strengths" && a + 1 < argc) {
      strengths.clear();
      std::stringstream ss(argv[++a]);
      for (std::string t; std::getline(ss, t, ',');) strengths.push_back(std::stod(t));
    } else {
      std::fprintf(stderr, "usage: texture_ring [--out DIR] [--strengths 1,0.5,...] [--no-colmap]\n");
      return 2;
    }
  }
  spdlog::set_level(spdlog::level::warn);
  std::printf("| texture strength | dage registered | centre RMSE / radius | rotation (deg) | time | COLMAP registered | centre RMSE / radius | rotation (deg) | time |\n");
  std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
  for (double strength : strengths) {
    SyntheticOptions so;
    so.num_frames = 12;
    so.orbit_arc_deg = 330;  // 30 degree steps, a closed ring
    so.texture_strength = strength;
    const SyntheticScene sc = GenerateSyntheticScene(so);
    char dir[64];
    std::snprintf(dir, sizeof dir, "/ring-%.3f", strength);
    const std::string scene_dir = out + dir;
    WriteSyntheticScene(sc, scene_dir);
    const Score d = RunDage(sc);
    const Score c = colmap ? RunColmap(scene_dir, sc) : Score{};
    std::printf("| %.3f | %s | %s |\n", strength, Cell(d).c_str(), colmap ? Cell(c).c_str() : "- | - | - | -");
    if (!d.note.empty()) std::printf("|  | dage: %s |\n", d.note.c_str());
    std::fflush(stdout);
  }
  return 0;
}
