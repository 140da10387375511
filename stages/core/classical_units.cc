#include "stages/core/classical_units.h"

#include <filesystem>

#include "base/atomic_file.h"
#include "base/error.h"
#include "base/json_file.h"
#include "base/path_exists.h"
#include "export/prediction_io.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

std::string SparseDir(const std::string& work_dir) { return work_dir + "/sparse"; }

nlohmann::json SparseReportJson(const ClassicalReport& r) {
  return {{"registered", r.registered},         {"unregistered", r.unregistered},
          {"focal_initial", r.focal_initial},   {"focal_final", r.focal_final},
          {"lens", r.lens},                     {"reprojection_rmse_px", r.reprojection_rmse_px},
          {"points", r.points},                 {"mean_track_length", r.mean_track_length},
          {"seconds_sparse", r.seconds_sparse}, {"features_per_image", r.features_per_image},
          {"model_guided_pairs", r.model_guided_pairs}};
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
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("malformed sparse unit report (") + e.what() + ")", "delete the core stage's .work folder and re-run");
  }
}

}  // namespace

Prediction ReadClassicalSparseUnit(const std::string& work_dir, ClassicalReport* report) {
  const std::string dir = SparseDir(work_dir);
  if (!PathExists(dir + "/report.json"))
    Fail(dir, "has no finished sparse model", "run the core stage's sparse unit first (dage run-unit WS core sparse:0)");
  ClassicalReport r;
  SparseReportFromJson(ReadJsonFile(dir + "/report.json"), dir + "/report.json", &r);
  if (report) *report = r;
  return ReadPrediction(dir);
}

Prediction ClassicalSparseUnit(const std::vector<Frame>& frames, const ClassicalOptions& opt, const KnownIntrinsics* known_intrinsics,
                               const std::vector<Pose>* known_poses, const std::string& work_dir, ClassicalReport* report) {
  const std::string dir = SparseDir(work_dir);
  if (PathExists(dir + "/report.json")) return ReadClassicalSparseUnit(work_dir, report);
  ClassicalReport r;
  const Prediction pred = RunClassicalSparse(frames, opt, known_intrinsics, &r, known_poses);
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
