#include "stages/core/classical_units.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <optional>

#include "base/atomic_file.h"
#include "base/error.h"
#include "base/json_file.h"
#include "base/path_exists.h"
#include "base/progress.h"
#include "base/raw_bytes.h"
#include "export/frames_io.h"
#include "export/prediction_io.h"
#include "stages/core/classical/features.h"
#include "stages/core/classical/matching.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

std::string SparseDir(const std::string& work_dir) { return work_dir + "/sparse"; }
std::string FeaturesPath(const std::string& work_dir, int i) { return work_dir + "/features/" + std::to_string(i) + ".bin"; }
std::string MatchesPath(const std::string& work_dir, int b) { return work_dir + "/matches/" + std::to_string(b) + ".bin"; }
std::string PairsPath(const std::string& work_dir) { return work_dir + "/pairs.bin"; }

void WritePairs(const std::string& path, const std::vector<std::pair<int, int>>& pairs) {
  RawBytesWriter b;
  b.PutVector(pairs);
  fs::create_directories(fs::path(path).parent_path());
  WriteFileAtomically(path, b.str());
}

std::vector<std::pair<int, int>> ReadPairs(const std::string& path, int frames) {
  RawBytesReader r(ReadFile(path), path);
  std::vector<std::pair<int, int>> pairs = r.GetVector<std::pair<int, int>>();
  r.End();
  for (const auto& [i, j] : pairs)
    if (i < 0 || j < 0 || i >= frames || j >= frames || i == j) Fail(path, "is corrupt (a pair names no frame of this run)", "delete it and re-run the pairs unit");
  return pairs;
}

// Matching unit b's share of the plan's pairs: the b-th of `units` contiguous runs. The pairs
// are in (i, j) order, so a run of them involves few first images, and with retrieval or a
// sequential window few second ones: a unit reads the features of those images only.
std::pair<size_t, size_t> BlockRange(size_t pairs, int b, int units) {
  return {pairs * size_t(b) / size_t(units), pairs * size_t(b + 1) / size_t(units)};
}

void WriteFeatures(const std::string& path, const ImageFeatures& f) {
  RawBytesWriter b;
  b.PutVector(f.keypoints);
  b.PutVector(f.scales);
  b.Put(int32_t(f.descriptors.rows)), b.Put(int32_t(f.descriptors.cols));
  const cv::Mat d = f.descriptors.isContinuous() ? f.descriptors : f.descriptors.clone();
  std::vector<float> desc(d.ptr<float>(), d.ptr<float>() + size_t(d.rows) * d.cols);
  b.PutVector(desc);
  b.PutVector(f.colors);
  b.Put(f.contrast_threshold);
  fs::create_directories(fs::path(path).parent_path());
  WriteFileAtomically(path, b.str());
}

ImageFeatures ReadFeatures(const std::string& path) {
  RawBytesReader r(ReadFile(path), path);
  ImageFeatures f;
  f.keypoints = r.GetVector<Eigen::Vector2d>();
  f.scales = r.GetVector<float>();
  const int rows = r.Get<int32_t>(), cols = r.Get<int32_t>();
  const std::vector<float> desc = r.GetVector<float>();
  if (rows < 0 || cols < 0 || desc.size() != size_t(rows) * cols) Fail(path, "is corrupt (descriptor size)", "delete it and re-run its unit");
  f.descriptors = cv::Mat(rows, cols, CV_32F);
  if (!desc.empty()) std::memcpy(f.descriptors.ptr<float>(), desc.data(), desc.size() * sizeof(float));
  f.colors = r.GetVector<cv::Vec3b>();
  f.contrast_threshold = r.Get<double>();
  r.End();
  return f;
}

// The verified pairs of one block, each with its index in the plan's pair list.
void WriteMatches(const std::string& path, const std::vector<std::pair<int, VerifiedPair>>& pairs) {
  RawBytesWriter b;
  b.Put(uint64_t(pairs.size()));
  for (const auto& [p, v] : pairs) {
    b.Put(int32_t(p)), b.Put(int32_t(v.i)), b.Put(int32_t(v.j)), b.Put(int32_t(v.homography_inliers));
    b.Put(v.F);
    b.PutVector(v.matches);
  }
  fs::create_directories(fs::path(path).parent_path());
  WriteFileAtomically(path, b.str());
}

std::vector<std::pair<int, VerifiedPair>> ReadMatches(const std::string& path) {
  RawBytesReader r(ReadFile(path), path);
  const uint64_t n = r.Get<uint64_t>();
  std::vector<std::pair<int, VerifiedPair>> out;
  for (uint64_t k = 0; k < n; ++k) {
    VerifiedPair v;
    const int p = r.Get<int32_t>();
    v.i = r.Get<int32_t>(), v.j = r.Get<int32_t>(), v.homography_inliers = r.Get<int32_t>();
    v.F = r.Get<Eigen::Matrix3d>();
    v.matches = r.GetVector<std::pair<int, int>>();
    out.emplace_back(p, std::move(v));
  }
  r.End();
  return out;
}

// Every frame's features: read from the features units' files; computed (in parallel, loading
// the image when the frame has none) and written where one is missing, so a killed run keeps the
// frames it finished.
std::vector<ImageFeatures> FeaturesOf(const std::vector<Frame>& frames, const ClassicalOptions& opt, const std::string& work_dir, int* read,
                                      const std::vector<int>* file_index = nullptr) {
  const int n = int(frames.size());
  std::vector<ImageFeatures> feats(n);
  std::vector<char> was_read(n, 0);
  fs::create_directories(work_dir + "/features");
  Progress prog("features", n);
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < n; ++i) {
    const std::string path = FeaturesPath(work_dir, file_index ? (*file_index)[i] : i);
    if (PathExists(path)) {
      feats[i] = ReadFeatures(path);
      was_read[i] = 1;
    } else {
      // A worker process has not loaded the pixels: only a frame whose unit is missing needs them.
      feats[i] = ExtractFeatures(frames[i].image.empty() ? LoadFrameImage(frames[i]) : frames[i].image, opt.features);
      WriteFeatures(path, feats[i]);
    }
    prog.Tick();
  }
  prog.Done();
  *read = int(std::count(was_read.begin(), was_read.end(), 1));
  return feats;
}

// The features units' files of the frames marked in `needed` (all when null); the others stay
// empty. A missing file fails naming it and the unit that needs it (`user`).
std::vector<ImageFeatures> ReadFeaturesUnits(const std::string& work_dir, size_t frames, const std::vector<char>* needed, const std::string& user) {
  std::vector<ImageFeatures> feats(frames);
  for (size_t i = 0; i < frames; ++i) {
    if (needed && !(*needed)[i]) continue;
    const std::string path = FeaturesPath(work_dir, int(i));
    if (!PathExists(path)) Fail(path, "is missing for " + user, "run features unit " + std::to_string(i) + " first");
    feats[i] = ReadFeatures(path);
  }
  return feats;
}

// Block b of `units` (BlockRange), matched and verified, each kept pair with its index in the plan.
std::vector<std::pair<int, VerifiedPair>> MatchBlock(const ClassicalMatchingPlan& plan, const std::vector<ImageFeatures>& matching_features, int b, int units,
                                                     const MatchingOptions& opt) {
  std::vector<int> index;
  std::vector<std::pair<int, int>> block;
  const auto [first, last] = BlockRange(plan.pairs.size(), b, units);
  for (size_t p = first; p < last; ++p) index.push_back(int(p)), block.push_back(plan.pairs[p]);
  const std::vector<VerifiedPair> verified = plan.Match(matching_features, block, opt);
  // Match keeps the pairs that verify, in order: find each one's place in the block.
  std::vector<std::pair<int, VerifiedPair>> out;
  size_t k = 0;
  for (const auto& v : verified) {
    while (k < block.size() && (block[k].first != v.i || block[k].second != v.j)) ++k;
    if (k == block.size()) Fail("matching unit " + std::to_string(b), "returned a pair it was not given", "report this as a bug");
    out.emplace_back(index[k], v);
    ++k;
  }
  return out;
}

nlohmann::json SparseReportJson(const ClassicalReport& r) {
  return {{"registered", r.registered},         {"unregistered", r.unregistered},
          {"focal_initial", r.focal_initial},   {"focal_final", r.focal_final},
          {"lens", r.lens},                     {"reprojection_rmse_px", r.reprojection_rmse_px},
          {"points", r.points},                 {"mean_track_length", r.mean_track_length},
          {"seconds_sparse", r.seconds_sparse}, {"features_per_image", r.features_per_image},
          {"model_guided_pairs", r.model_guided_pairs}, {"sparse_units_reused", r.sparse_units_reused},
          {"covariant_features", r.covariant_features}};
}

void SparseReportFromJson(const nlohmann::json& j, const std::string& path, ClassicalReport* r) {
  try {
    r->registered = j.at("registered");
    r->unregistered = j.at("unregistered").get<std::vector<std::string>>();
    r->focal_initial = j.at("focal_initial");
    r->focal_final = j.at("focal_final");
    r->lens = j.at("lens").get<std::vector<std::array<double, 4>>>();
    r->reprojection_rmse_px = j.at("reprojection_rmse_px");
    r->points = j.at("points");
    r->mean_track_length = j.at("mean_track_length");
    r->seconds_sparse = j.at("seconds_sparse");
    r->features_per_image = j.at("features_per_image").get<std::map<std::string, int>>();
    r->model_guided_pairs = j.at("model_guided_pairs");
    r->sparse_units_reused = j.at("sparse_units_reused");
    r->covariant_features = j.at("covariant_features");
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("malformed sparse unit report (") + e.what() + ")", "delete the core stage's .work folder and re-run");
  }
}

}  // namespace

Prediction ReadClassicalSparseUnit(const std::string& work_dir, ClassicalReport* report) {
  const std::string dir = SparseDir(work_dir);
  if (!PathExists(dir + "/report.json"))
    Fail(dir, "has no finished sparse model", "run the core stage's mapping unit first (dage run-unit WS core mapping:0)");
  ClassicalReport r;
  SparseReportFromJson(ReadJsonFile(dir + "/report.json"), dir + "/report.json", &r);
  if (report) *report = r;
  return ReadPrediction(dir);
}

Prediction ClassicalWithSharedFeatures(const std::vector<Frame>& frames, const std::vector<int>& sequence_index, const ClassicalOptions& opt,
                                       const KnownIntrinsics* known_intrinsics, const std::string& work_dir, ClassicalReport* report) {
  if (sequence_index.size() != frames.size()) Fail("classical core", "was given " + std::to_string(sequence_index.size()) + " sequence indices for " + std::to_string(frames.size()) + " frames", "report this as a bug");
  ClassicalSparseInputs inputs;
  int read = 0;
  inputs.features = FeaturesOf(frames, opt, work_dir, &read, &sequence_index);
  inputs.plan = PlanClassicalMatching(frames, opt, known_intrinsics, inputs.features);
  inputs.verified = inputs.plan.Match(inputs.plan.MatchingFeatures(inputs.features), inputs.plan.pairs, opt.matching);
  Prediction pred = RunClassicalSparse(frames, opt, known_intrinsics, report, nullptr, &inputs);
  RunClassicalDense(frames, opt, pred, report, "");
  if (report) report->sparse_units_reused = read;
  return pred;
}

void ClassicalFeaturesUnit(const Frame& frame, const ClassicalOptions& opt, const std::string& work_dir, int i) {
  WriteFeatures(FeaturesPath(work_dir, i), ExtractFeatures(frame.image, opt.features));
}

void ClassicalPairsUnit(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                        const std::string& work_dir) {
  const std::vector<ImageFeatures> feats = ReadFeaturesUnits(work_dir, frames.size(), nullptr, "the pairs unit");
  WritePairs(PairsPath(work_dir), PlanClassicalMatching(frames, opt, known_intrinsics, feats).pairs);
}

void ClassicalMatchingUnit(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                           const std::string& work_dir, int b, int units) {
  const std::string pairs_path = PairsPath(work_dir);
  if (!PathExists(pairs_path)) Fail(pairs_path, "is missing for matching unit " + std::to_string(b), "run the pairs unit first");
  const std::vector<std::pair<int, int>> pairs = ReadPairs(pairs_path, int(frames.size()));
  // The features of this block's images only.
  const auto [first, last] = BlockRange(pairs.size(), b, units);
  std::vector<char> needed(frames.size(), 0);
  for (size_t p = first; p < last; ++p) needed[pairs[p].first] = needed[pairs[p].second] = 1;
  const std::vector<ImageFeatures> feats = ReadFeaturesUnits(work_dir, frames.size(), &needed, "matching unit " + std::to_string(b));
  const ClassicalMatchingPlan plan = PlanClassicalMatching(frames, opt, known_intrinsics, feats, &pairs);
  WriteMatches(MatchesPath(work_dir, b), MatchBlock(plan, plan.MatchingFeatures(feats), b, units, opt.matching));
}

Prediction ClassicalSparseUnit(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                               const std::vector<Pose>* known_poses, const std::string& work_dir, int matching_units, ClassicalReport* report) {
  const std::string dir = SparseDir(work_dir);
  if (PathExists(dir + "/report.json")) return ReadClassicalSparseUnit(work_dir, report);
  // The features and matching units: read where they are done (by other processes or a run that
  // was killed), computed here and written as they finish where they are not.
  ClassicalSparseInputs inputs;
  int features_read = 0, blocks_read = 0;
  inputs.features = FeaturesOf(frames, opt, work_dir, &features_read);
  // The pairs unit's choice when it ran (the matching units' blocks were cut from it), else
  // chosen here and written for them.
  const std::string pairs_path = PairsPath(work_dir);
  if (PathExists(pairs_path)) {
    const std::vector<std::pair<int, int>> pairs = ReadPairs(pairs_path, int(frames.size()));
    inputs.plan = PlanClassicalMatching(frames, opt, known_intrinsics, inputs.features, &pairs);
  } else {
    inputs.plan = PlanClassicalMatching(frames, opt, known_intrinsics, inputs.features);
    WritePairs(pairs_path, inputs.plan.pairs);
  }
  const ClassicalMatchingPlan& plan = inputs.plan;
  std::vector<ImageFeatures> matching_features;
  std::vector<std::pair<int, VerifiedPair>> all;
  Progress prog("matching", matching_units);
  for (int b = 0; b < matching_units; ++b) {
    const std::string path = MatchesPath(work_dir, b);
    std::vector<std::pair<int, VerifiedPair>> block;
    if (PathExists(path)) {
      block = ReadMatches(path);
      ++blocks_read;
    } else {
      if (matching_features.empty()) matching_features = plan.MatchingFeatures(inputs.features);
      block = MatchBlock(plan, matching_features, b, matching_units, opt.matching);
      WriteMatches(path, block);
    }
    for (auto& pv : block) all.push_back(std::move(pv));
    prog.Tick();
  }
  prog.Done();
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& c) { return a.first < c.first; });
  for (auto& [p, v] : all) inputs.verified.push_back(std::move(v));
  ClassicalReport r;
  const Prediction pred = RunClassicalSparse(frames, opt, known_intrinsics, &r, known_poses, &inputs);
  r.sparse_units_reused = features_read + blocks_read;
  // Into a partial folder first: a sparse folder is complete or absent (report.json last).
  const std::string partial = dir + ".partial";
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial);
  WritePrediction(partial, pred);
  WriteJsonFile(partial + "/report.json", SparseReportJson(r));
  fs::remove_all(dir, ec);
  fs::rename(partial, dir, ec);
  if (ec) Fail(dir, "cannot move the sparse model into place: " + ec.message(), "check the workspace is writable");
  SyncDirectory(work_dir);
  return ReadClassicalSparseUnit(work_dir, report);
}

}  // namespace dage
