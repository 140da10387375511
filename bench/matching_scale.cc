// Matching cost against collection size: unordered synthetic collections of N images (a
// handheld walk around the whole room, frames shuffled), pairs chosen by image retrieval
// (vocabulary tree, k neighbours per image) and verified, next to exhaustive matching. Prints a
// Markdown table: candidate and verified pairs, seconds for pair selection and for matching and
// verification, seconds per image. Retrieval grows as N k; exhaustive as N^2 / 2 (measured up to
// --exhaustive-max images, beyond that projected from its per-pair cost).
//
//   build/bench/matching_scale [--sizes 50,200,500] [--k 20] [--exhaustive-max 200]
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "datasets/synthetic_scene.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/matching.h"

using namespace dage;

namespace {

double Seconds(std::chrono::steady_clock::time_point a) { return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count(); }

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> v;
  std::stringstream ss(s);
  for (std::string t; std::getline(ss, t, ',');) v.push_back(std::stoi(t));
  return v;
}

struct Run {
  size_t candidates = 0, verified = 0;
  double select_s = 0, match_s = 0;
};

Run Match(const std::vector<ImageFeatures>& feats, const std::vector<Eigen::Matrix3d>& K, MatchingOptions mo) {
  Run r;
  auto t0 = std::chrono::steady_clock::now();
  const auto pairs = SelectPairs(feats, mo, false);
  r.select_s = Seconds(t0);
  r.candidates = pairs.size();
  t0 = std::chrono::steady_clock::now();
  r.verified = MatchAndVerify(feats, pairs, K, true, mo).size();
  r.match_s = Seconds(t0);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> sizes = {50, 200, 500};
  int k = 20, exhaustive_max = 200;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--sizes")) sizes = ParseList(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--k")) k = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--exhaustive-max")) exhaustive_max = std::atoi(argv[i + 1]);
  }
  spdlog::set_level(spdlog::level::warn);
  std::printf("| images | mode | candidate pairs | verified pairs | select s | match+verify s | s per image |\n");
  std::printf("| ---: | --- | ---: | ---: | ---: | ---: | ---: |\n");
  for (int n : sizes) {
    const SyntheticScene sc = GenerateSyntheticScene(RoomWalk(n));
    std::vector<int> order(n);
    for (int i = 0; i < n; ++i) order[i] = i;
    std::mt19937 rng(5);
    std::shuffle(order.begin(), order.end(), rng);
    FeatureOptions fo;
    fo.max_features = 2000;
    std::vector<ImageFeatures> feats(n);
#pragma omp parallel for schedule(dynamic, 1)
    for (int i = 0; i < n; ++i) feats[i] = ExtractFeatures(sc.images[order[i]], fo);
    std::vector<Eigen::Matrix3d> K(n, sc.intrinsics.K());
    MatchingOptions mo;
    mo.mode = "retrieval";
    mo.retrieval_neighbours = k;
    const Run r = Match(feats, K, mo);
    std::printf("| %d | retrieval, k = %d | %zu | %zu | %.1f | %.1f | %.3f |\n", n, k, r.candidates, r.verified, r.select_s, r.match_s,
                (r.select_s + r.match_s) / n);
    std::fflush(stdout);
    mo.mode = "exhaustive";
    if (n <= exhaustive_max) {
      const Run e = Match(feats, K, mo);
      std::printf("| %d | exhaustive | %zu | %zu | %.1f | %.1f | %.3f |\n", n, e.candidates, e.verified, e.select_s, e.match_s, (e.select_s + e.match_s) / n);
    } else {
      const double per_pair = r.match_s / std::max<size_t>(1, r.candidates);
      const size_t all = size_t(n) * (n - 1) / 2;
      std::printf("| %d | exhaustive (projected) | %zu | | | %.0f | %.3f |\n", n, all, per_pair * all, per_pair * all / n);
    }
    std::fflush(stdout);
  }
  return 0;
}
