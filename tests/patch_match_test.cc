// PatchMatch's pieces: the NCC kernel (both instruction sets against the textbook formula) and
// depth priors (reading, scale alignment, fewer iterations to the same accuracy).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <random>

#include "base/atomic_file.h"
#include "base/error.h"
#include "export/npy_io.h"
#include "stages/core/classical/depth_prior.h"
#include "stages/core/classical/patch_match.h"
#include "stages/core/classical/patch_match_cost.h"
#include "stages/eval/metrics.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {

// Weighted NCC of the reference window with the source sampled bilinearly at the warped
// positions, in double precision, straight from the definition.
double DirectNccCost(const std::vector<float>& ref_vals, const std::vector<float>& weights, const std::vector<float>& dx,
                     const std::vector<float>& dy, const WarpedWindow& h, const cv::Mat& src) {
  double sw = 0, sr = 0, ss = 0, srr = 0, sss = 0, srs = 0;
  for (size_t k = 0; k < ref_vals.size(); ++k) {
    const double pz = h.bz + dx[k] * h.ez + dy[k] * h.fz;
    const double u = std::clamp((h.bx + dx[k] * h.ex + dy[k] * h.fx) / pz, 0.0, double(src.cols - 1));
    const double v = std::clamp((h.by + dx[k] * h.ey + dy[k] * h.fy) / pz, 0.0, double(src.rows - 1));
    const int x0 = int(u), y0 = int(v), x1 = std::min(x0 + 1, src.cols - 1), y1 = std::min(y0 + 1, src.rows - 1);
    const double tx = u - x0, ty = v - y0;
    const double s = (src.at<float>(y0, x0) * (1 - tx) + src.at<float>(y0, x1) * tx) * (1 - ty) +
                     (src.at<float>(y1, x0) * (1 - tx) + src.at<float>(y1, x1) * tx) * ty;
    const double w = weights[k], r = ref_vals[k];
    sw += w; sr += w * r; ss += w * s; srr += w * r * r; sss += w * s * s; srs += w * r * s;
  }
  const double mr = sr / sw, ms = ss / sw;
  const double cov = srs / sw - mr * ms, vr = srr / sw - mr * mr, vs = sss / sw - ms * ms;
  return std::clamp(1.0 - cov / std::sqrt(vr * vs), 0.0, 2.0);
}

// The scene's frames and a prediction with their true cameras and poses, with up to
// points_per_frame sparse points per frame drawn on the true depth (one-frame tracks, as SfM
// seeds PatchMatch). before_points(i) runs for frame i before its points are drawn, so a caller
// drawing from rng for the frame too keeps one order of draws.
Prediction TruePrediction(const SyntheticScene& sc, std::mt19937& rng, int points_per_frame, std::vector<Frame>* frames,
                          const std::function<void(size_t)>& before_points = {}) {
  Prediction pred;
  for (size_t i = 0; i < sc.images.size(); ++i) {
    Frame f;
    f.name = std::to_string(i) + ".png";
    f.image = sc.images[i];
    f.width = f.image.cols;
    f.height = f.image.rows;
    frames->push_back(f);
    FramePrediction fp;
    fp.name = f.name;
    fp.registered = true;
    fp.intrinsics = sc.intrinsics;
    fp.pose = sc.poses[i];
    pred.frames.push_back(fp);
    if (before_points) before_points(i);
    for (int k = 0; k < points_per_frame; ++k) {
      const int x = int(rng() % unsigned(f.width)), y = int(rng() % unsigned(f.height));
      const float z = sc.depth[i].at<float>(y, x);
      if (!(z > 0)) continue;
      SparsePoint sp;
      sp.xyz = sc.poses[i].R * Eigen::Vector3d((x - sc.intrinsics.cx) / sc.intrinsics.fx * z, (y - sc.intrinsics.cy) / sc.intrinsics.fy * z, z) +
               sc.poses[i].t;
      sp.track.push_back({int(i), -1});
      pred.sparse.points.push_back(sp);
    }
  }
  return pred;
}

}  // namespace

TEST(PatchMatchKernel, BothVersionsEqualTheTextbookWeightedNcc) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  cv::Mat src(48, 64, CV_32F);
  for (int y = 0; y < src.rows; ++y)
    for (int x = 0; x < src.cols; ++x) src.at<float>(y, x) = 0.5f + 0.4f * std::sin(0.3f * x + 0.2f * y) * U(rng);
  const GrayImage img = GrayImage::FromMat(src.ptr<float>(), src.cols, src.rows);
  std::printf("[ kernel ] AVX2+FMA version %s\n", WindowNccUsesAvx2() ? "in use" : "not available (portable only)");
  for (int trial = 0; trial < 200; ++trial) {
    // 36 samples padded to 40, as an 11x11 window sampled every second pixel.
    std::vector<float> dx, dy, ref_vals, w;
    for (int j = -5; j <= 5; j += 2)
      for (int i = -5; i <= 5; i += 2) {
        dx.push_back(float(i));
        dy.push_back(float(j));
        ref_vals.push_back(U(rng));
        w.push_back(0.1f + U(rng));
      }
    double sw = 0, s1 = 0, s2 = 0;
    for (size_t k = 0; k < w.size(); ++k) { sw += w[k]; s1 += w[k] * ref_vals[k]; s2 += w[k] * ref_vals[k] * ref_vals[k]; }
    const double mean = s1 / sw, sd = std::sqrt(s2 / sw - mean * mean);
    std::vector<float> wn(40, 0.f), a(40, 0.f), dxp = dx, dyp = dy;
    for (size_t k = 0; k < w.size(); ++k) {
      wn[k] = float(w[k] / sw);
      a[k] = float(wn[k] * (ref_vals[k] - mean) / sd);
    }
    dxp.resize(40, 0.f);
    dyp.resize(40, 0.f);
    const RefWindowView win{40, dxp.data(), dyp.data(), wn.data(), a.data()};
    // A mild projective warp around a random centre, sometimes reaching past the border.
    const float cx = 2 + U(rng) * 60, cy = 2 + U(rng) * 44;
    const WarpedWindow h{cx, cy, 1.f, 1.f + 0.2f * (U(rng) - 0.5f), 0.1f * (U(rng) - 0.5f), 0.002f * (U(rng) - 0.5f),
                         0.1f * (U(rng) - 0.5f), 1.f + 0.2f * (U(rng) - 0.5f), 0.002f * (U(rng) - 0.5f)};
    const double expected = DirectNccCost(ref_vals, w, dx, dy, h, src);
    EXPECT_NEAR(WindowNccCost(win, h, img.Plane()), expected, 2e-4) << "trial " << trial;
    EXPECT_NEAR(WindowNccCostPortable(win, h, img.Plane()), expected, 2e-4) << "trial " << trial;
  }
}

TEST(DepthPrior, ReadsDepthsAndPointmapsAndNamesWhatIsWrong) {
  const test::TempDir tmp("depth_prior");
  const std::string dir = tmp.path();
  std::vector<Frame> frames(3);
  frames[0].name = "a.png";
  frames[1].name = "b.jpg";
  frames[2].name = "c.png";
  cv::Mat depth(4, 5, CV_32F, cv::Scalar(2.f));
  depth.at<float>(0, 0) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(0, 1) = -1.f;
  WriteMatNpy(dir + "/a.npy", depth);
  cv::Mat pm(4, 5, CV_64FC3, cv::Scalar(0.1, 0.2, 3.0));
  WriteMatNpy(dir + "/b.jpg.npy", pm);
  const auto priors = LoadDepthPriors(dir, frames);
  ASSERT_EQ(priors.size(), 3u);
  EXPECT_EQ(priors[0].type(), CV_32F);
  EXPECT_EQ(priors[0].at<float>(0, 0), 0.f);  // NaN: unknown
  EXPECT_EQ(priors[0].at<float>(0, 1), 0.f);  // negative: unknown
  EXPECT_EQ(priors[0].at<float>(1, 1), 2.f);
  EXPECT_FLOAT_EQ(priors[1].at<float>(2, 2), 3.f);  // a pointmap's z
  EXPECT_TRUE(priors[2].empty());                   // no file: starts from random planes
  const test::TempDir tmp_empty("depth_prior_empty");
  const std::string empty = tmp_empty.path();
  try {
    LoadDepthPriors(empty, frames);
    FAIL() << "no error for a folder without priors";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(empty), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadDepthPriors(dir + "/missing", frames), Error);
}

// A prior of the ground truth with 10 % per-pixel noise and an unknown global scale: after one
// propagation iteration PatchMatch is as accurate as without it after four.
TEST(DepthPrior, ANoisyPriorInAnyScaleNeedsFewerIterations) {
  const auto& sc = test::CachedScene(320, 240, 8);
  std::vector<Frame> frames;
  std::mt19937 rng(11);
  std::normal_distribution<float> noise(0.f, 0.1f);
  std::vector<cv::Mat> priors;
  // Sparse points as SfM gives them: they fix the prior's scale and seed both runs alike.
  const Prediction base = TruePrediction(sc, rng, 200, &frames, [&](size_t i) {
    cv::Mat d = sc.depth[i].clone();
    for (int y = 0; y < d.rows; ++y)
      for (int x = 0; x < d.cols; ++x) d.at<float>(y, x) *= 3.7f * std::clamp(1.f + noise(rng), 0.5f, 1.5f);
    priors.push_back(d);
  });
  auto run = [&](int iterations, bool with_prior) {
    PatchMatchOptions opt;
    opt.iterations = iterations;
    Prediction p = base;
    RunPatchMatch(frames, opt, p, with_prior ? priors : std::vector<cv::Mat>{});
    std::vector<cv::Mat> z;
    for (const auto& f : p.frames) {
      cv::Mat d;
      cv::extractChannel(f.points, d, 2);
      z.push_back(d);
    }
    return EvaluateDepth(z, sc.depth, false, 1.25);
  };
  const DepthMetrics four = run(4, false), one = run(1, false), one_prior = run(1, true);
  std::printf("[ prior ] AbsRel / coverage: 4 iterations %.4f / %.3f, 1 iteration %.4f / %.3f, 1 iteration with the prior %.4f / %.3f\n",
              four.abs_rel, four.coverage, one.abs_rel, one.coverage, one_prior.abs_rel, one_prior.coverage);
  EXPECT_LE(one_prior.abs_rel, four.abs_rel * 1.05);
  EXPECT_GE(one_prior.coverage, four.coverage - 0.01);
  EXPECT_LT(one_prior.abs_rel, one.abs_rel);
}

// A per-frame unit of the dense pass needs the images of its frame's neighbourhood only (a
// worker loads no others) and writes the map the whole pass writes, byte for byte.
TEST(PatchMatchUnits, AUnitReadsOnlyItsNeighbourhoodAndWritesTheMapOfTheWholePass) {
  const auto& sc = test::CachedScene(160, 120, 16);
  std::vector<Frame> frames;
  std::mt19937 rng(5);
  const Prediction base = TruePrediction(sc, rng, 100, &frames);
  PatchMatchOptions opt;
  opt.num_sources = 2;
  opt.iterations = 2;
  test::TempDir whole("pm-units-whole"), units("pm-units-apart");
  Prediction all = base;
  RunPatchMatch(frames, opt, all, {}, whole.path());
  // Frames without pixels except those a unit needs.
  auto frames_for = [&](const PatchMatchUnit& u, int* count) {
    const std::vector<char> needed = PatchMatchFramesNeeded(base, opt, &u, false);
    std::vector<Frame> out = frames;
    *count = 0;
    for (size_t i = 0; i < out.size(); ++i) {
      if (!needed[i]) out[i].image.release();
      *count += needed[i];
    }
    return out;
  };
  const int r = 7;
  int photometric_frames = 0, geometric_frames = 0;
  const PatchMatchUnit geometric_unit{true, r};
  frames_for(geometric_unit, &geometric_frames);
  for (int s : SelectSourceFrames(base, r, opt.num_sources, opt.min_tri_angle_deg)) {
    const PatchMatchUnit u{false, s};
    Prediction p = base;
    RunPatchMatch(frames_for(u, &photometric_frames), opt, p, {}, units.path(), &u);
    EXPECT_EQ(photometric_frames, 1 + opt.num_sources);
  }
  {
    const PatchMatchUnit u{false, r};
    Prediction p = base;
    RunPatchMatch(frames_for(u, &photometric_frames), opt, p, {}, units.path(), &u);
  }
  Prediction p = base;
  int count = 0;
  RunPatchMatch(frames_for(geometric_unit, &count), opt, p, {}, units.path(), &geometric_unit);
  std::printf("[ units ] images: photometric unit %d, geometric unit %d, of %zu frames\n", photometric_frames, geometric_frames, frames.size());
  EXPECT_LT(geometric_frames, int(frames.size()));
  EXPECT_LE(geometric_frames, 1 + opt.num_sources + opt.num_sources * opt.num_sources);
  char name[64];
  std::snprintf(name, sizeof name, "geometric_%05d.bin", r);
  ASSERT_TRUE(fs::exists(units / name));
  EXPECT_EQ(ReadFile(units / name), ReadFile(whole / name));
}
