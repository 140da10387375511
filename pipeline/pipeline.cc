#include "pipeline/pipeline.h"

#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <filesystem>

#include "datasets/loaders.h"
#include "pipeline/progress.h"
#include "scene/atomic_file.h"
#include "scene/error.h"
#include "scene/json_utils.h"
#include "scene/ply_io.h"
#include "scene/prediction_io.h"
#include "scene/sha256.h"
#include "stages/core/classical/classical_core.h"
#include "stages/core/dage_core.h"
#include "stages/eval/eval.h"
#include "stages/export/export_stage.h"
#include "stages/fuse/fuse.h"
#include "stages/ingest/ingest.h"
#include "stages/mesh/mesh.h"
#include "stages/refine/refine.h"

namespace dage {
namespace fs = std::filesystem;

const std::vector<std::string> kStageOrder = {"ingest", "core", "refine", "fuse", "mesh", "export", "eval"};

namespace {

int StageIndex(const std::string& s) {
  for (size_t i = 0; i < kStageOrder.size(); ++i)
    if (kStageOrder[i] == s) return int(i);
  Fail("--from/--until", "unknown stage '" + s + "'", "use one of ingest, core, refine, fuse, mesh, export, eval");
}

// Listing of the input (names, sizes, modification times): ingest re-runs when it changes.
std::string InputDigest(const std::string& input) {
  std::string s;
  if (fs::is_directory(input)) {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(input))
      if (e.is_regular_file()) names.push_back(e.path().string());
    std::sort(names.begin(), names.end());
    for (const auto& n : names)
      s += n + ":" + std::to_string(fs::file_size(n)) + ":" + std::to_string(fs::last_write_time(n).time_since_epoch().count()) + "\n";
  } else if (fs::exists(input)) {
    s = input + ":" + std::to_string(fs::file_size(input)) + ":" + std::to_string(fs::last_write_time(input).time_since_epoch().count());
  }
  return Sha256Hex(s);
}

std::string PredictionDir(const Workspace& ws, const PipelineOptions& opt) {
  return opt.refine ? ws.Dir("refine") : ws.Dir("core");
}

void CheckOptions(const PipelineOptions& opt) {
  if (opt.core != "classical" && opt.core != "dage") Fail("--core", "unknown core '" + opt.core + "'", "use classical or dage");
  if (opt.core == "dage" && (opt.dage.weights.empty() || opt.dage.config.empty()))
    Fail("--core dage", "needs --weights W.safetensors and --config C.json", "give both, or use --core classical");
  if (opt.core != "dage" && (!opt.dage.weights.empty()))
    Fail("--weights", "only applies to --core dage", "add --core dage or drop --weights");
  if (opt.classical.known_intrinsics && opt.classical.per_frame_camera)
    Fail("--intrinsics", "conflicts with --camera per-frame (one fixed camera is given)", "drop one of them");
  if (opt.classical.known_intrinsics) {
    const auto& k = *opt.classical.known_intrinsics;
    if (!(k.fx > 0 && k.fy > 0)) Fail("--intrinsics", "focal lengths must be positive", "give fx,fy,cx,cy with fx, fy > 0");
  }
}

// Runs fn into "<stage>.partial" and swaps it in for "<stage>" when it succeeds, so a stage's
// folder is either its previous complete output or its new complete output.
void RunIntoStageDir(const Workspace& ws, const std::string& stage, const std::function<void(const std::string&)>& fn) {
  const std::string final_dir = ws.Dir(stage), partial = final_dir + ".partial";
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial);
  fn(partial);
  fs::remove_all(final_dir, ec);
  fs::rename(partial, final_dir, ec);
  if (ec) Fail(final_dir, "cannot move stage output into place: " + ec.message(), "check the workspace is writable");
  SyncDirectory(ws.Root());
}

void WriteJson(const std::string& path, const nlohmann::json& j) { WriteFileAtomically(path, j.dump(1)); }

}  // namespace

bool InterruptRequested() { return Progress::InterruptRequested(); }
void RequestInterrupt() { Progress::RequestInterrupt(); }

nlohmann::json StageParams(const std::string& stage, const PipelineOptions& o) {
  nlohmann::json j;
  if (stage == "ingest") {
    j = {{"input", o.input.empty() ? "" : fs::absolute(o.input).string()}, {"every", o.ingest.every}, {"max_frames", o.ingest.max_frames},
         {"skip_bad", o.ingest.skip_bad}, {"per_frame_camera", o.ingest.per_frame_camera}, {"max_pixels", o.ingest.max_pixels}, {"glob", o.ingest.glob}};
  } else if (stage == "core") {
    j["core"] = o.core;
    if (o.core == "classical") {
      const auto& c = o.classical;
      j["features"] = {c.features.max_features, c.features.contrast_threshold, c.features.edge_threshold, c.features.max_image_size};
      j["matching"] = {c.matching.mode, c.matching.exhaustive_max_frames, c.matching.sequential_window, c.matching.loop_candidates,
                       c.matching.ratio, c.matching.min_inliers, c.matching.max_error_px};
      j["mapper"] = {c.mapper.init_min_angle_deg, c.mapper.min_tri_angle_deg, c.mapper.max_reproj_px, c.mapper.min_pnp_inliers,
                     c.mapper.refine_focal, c.mapper.refine_principal_point};
      j["mvs"] = {c.mvs.scale, c.mvs.max_side, c.mvs.num_sources, c.mvs.window_radius, c.mvs.window_step, c.mvs.iterations,
                  c.mvs.ncc_cost_max, c.mvs.geom_min_consistent, c.mvs.seed, c.mvs.geom_iterations, c.mvs.geom_weight,
                  c.mvs.geom_max_cost_px, c.mvs.top_k_sources, c.mvs.geom_max_rel_depth, c.mvs.speckle_max_area_px,
                  c.mvs.speckle_rel_depth};
      j["per_frame_camera"] = c.per_frame_camera;
      j["dense"] = c.dense;
      if (c.known_intrinsics) j["intrinsics"] = ToJson(*c.known_intrinsics);
    } else {
      j["weights"] = o.dage.weights.empty() ? "" : fs::absolute(o.dage.weights).string();
      j["weights_digest"] = fs::exists(o.dage.weights) ? std::to_string(fs::file_size(o.dage.weights)) : "";
      j["config"] = o.dage.config.empty() ? "" : fs::absolute(o.dage.config).string();
      j["section"] = o.dage.section;
      j["hr_tokens"] = o.dage.hr_tokens;
    }
  } else if (stage == "refine") {
    const auto& r = o.refine_opt;
    j = {{"enabled", o.refine}, {"focal", r.refine_focal}, {"per_frame_focal", r.per_frame_focal}, {"free_scale", r.free_scale},
         {"huber", r.huber_px}, {"iters", r.max_iterations}, {"features", r.max_features}};
  } else if (stage == "fuse") {
    const auto& f = o.fuse;
    j = {{"conf", f.conf_threshold}, {"conf_pct", f.conf_percentile}, {"edge", f.edge_rel_depth}, {"mask_dir", f.mask_dir},
         {"k", f.min_consistent_views}, {"cons", f.consistency_rel_depth}, {"icp", f.icp}, {"voxel", f.voxel_size_rel},
         {"sor", {f.outlier_neighbours, f.outlier_std}}, {"normals", f.normal_neighbours}, {"refine", o.refine}};
  } else if (stage == "mesh") {
    const auto& m = o.mesh;
    j = {{"method", m.method}, {"spacing", m.poisson_spacing_factor}, {"angle", m.poisson_sm_angle}, {"radius", m.poisson_sm_radius},
         {"distance", m.poisson_sm_distance}, {"far", m.max_distance_factor}, {"edge", m.max_edge_factor}, {"components", m.keep_components},
         {"obj", m.obj}};
  } else if (stage == "export") {
    const auto& e = o.exporter;
    j = {{"formats", e.formats}, {"model", e.camera_model}, {"per_frame", e.per_frame_cameras}, {"rel", e.track_rel_depth},
         {"single", e.keep_single_view}, {"max_points", e.max_points}, {"voxel", e.voxel_rel}, {"ascii", e.ascii_ply}};
  } else if (stage == "eval") {
    const auto& e = o.eval;
    j = {{"gt", e.gt.empty() ? "" : fs::absolute(e.gt).string()}, {"metric", e.metric}, {"icp", e.icp_threshold},
         {"fscore", e.fscore_threshold}, {"delta", e.delta_threshold}, {"pdelta", e.pointmap_delta}};
  }
  return j;
}

std::vector<StageOutcome> RunPipeline(const PipelineOptions& opt) {
  CheckOptions(opt);
  if (opt.workspace.empty()) Fail("-o", "no workspace folder given", "pass -o WS");
  Workspace ws(opt.workspace);
  const int from = opt.from_stage.empty() ? int(kStageOrder.size()) : StageIndex(opt.from_stage);
  const int until = StageIndex(opt.until_stage);
  std::vector<StageOutcome> outcomes;
  std::string upstream;  // digest of what the next stage reads
  for (int si = 0; si <= until; ++si) {
    const std::string stage = kStageOrder[si];
    if (InterruptRequested()) Fail(opt.workspace, "interrupted before stage " + stage, "re-run the same command to resume");
    const nlohmann::json params = StageParams(stage, opt);
    std::string key_src = stage + "|" + params.dump() + "|" + upstream;
    if (stage == "ingest") key_src += "|" + InputDigest(opt.input);
    const std::string key = Sha256Hex(key_src);
    StageOutcome out{stage, "", 0};
    const bool skip = (stage == "refine" && !opt.refine) || (stage == "eval" && opt.eval.gt.empty()) ||
                      (stage == "mesh" && opt.mesh.method == "none");
    if (skip) {
      if (ws.Status(stage) != "skipped" || !ws.IsUpToDate(stage, key)) ws.MarkSkipped(stage, key, "not requested");
      out.status = "skipped";
      outcomes.push_back(out);
      if (stage != "refine") upstream += "|" + ws.OutputDigest(stage);
      continue;
    }
    if (si < from && (ws.IsUpToDate(stage, key) || (opt.reuse_earlier_stages && ws.Status(stage) == "done"))) {
      out.status = "up-to-date";
      outcomes.push_back(out);
      upstream = upstream + "|" + ws.OutputDigest(stage);
      continue;
    }
    if (stage == "ingest" && opt.input.empty()) {
      if (ws.Status("ingest") == "done") {  // stage commands on an existing workspace
        out.status = "up-to-date";
        outcomes.push_back(out);
        upstream += "|" + ws.OutputDigest(stage);
        continue;
      }
      Fail(opt.workspace, "has no ingested frames", "run dage reconstruct INPUT -o WS first");
    }
    spdlog::info("stage {}: running", stage);
    const auto t0 = std::chrono::steady_clock::now();
    const std::string frames_dir = ws.Dir("ingest");
    try {
      RunIntoStageDir(ws, stage, [&](const std::string& dir) {
        if (stage == "ingest") {
          const IngestReport rep = RunIngest(opt.input, dir, opt.ingest);
          for (const auto& p : rep.problems) spdlog::warn("ingest: skipped {}", p);
          WriteJson(dir + "/report.json", {{"frames", rep.frames}, {"problems", rep.problems}});
        } else if (stage == "core") {
          const auto frames = LoadFrames(frames_dir);
          Prediction pred;
          nlohmann::json rep;
          if (opt.core == "classical") {
            ClassicalReport cr;
            pred = RunClassicalCore(frames, opt.classical, &cr);
            rep = {{"core", "classical"}, {"registered", cr.registered}, {"unregistered", cr.unregistered}, {"focal_initial", cr.focal_initial},
                   {"focal_final", cr.focal_final}, {"reprojection_rmse_px", cr.reprojection_rmse_px}, {"points", cr.points},
                   {"mean_track_length", cr.mean_track_length}, {"seconds_sparse", cr.seconds_sparse}, {"seconds_dense", cr.seconds_dense}};
          } else {
            pred = RunDageCore(frames, opt.dage, &rep);
          }
          WritePrediction(dir, pred);
          WriteJson(dir + "/report.json", rep);
        } else if (stage == "refine") {
          const auto frames = LoadFrames(frames_dir);
          Prediction pred = ReadPrediction(ws.Dir("core"));
          const RefineReport rr = RefinePrediction(frames, pred, opt.refine_opt);
          WritePrediction(dir, pred);
          WriteJson(dir + "/report.json", {{"rmse_before_px", rr.rmse_before_px}, {"rmse_after_px", rr.rmse_after_px}, {"tracks", rr.tracks},
                                           {"observations", rr.observations}, {"pairs", rr.pairs}, {"per_frame_error_px", rr.per_frame_error_px},
                                           {"rejected", rr.rejected}});
        } else if (stage == "fuse") {
          const auto frames = LoadFrames(frames_dir);
          Prediction pred = ReadPrediction(PredictionDir(ws, opt));
          FuseReport fr;
          const PointCloud cloud = FusePrediction(frames, pred, opt.fuse, &fr);
          if (cloud.size() == 0) Fail(PredictionDir(ws, opt), "fusion kept no points", "lower --conf or check the core's output");
          WritePly(dir + "/cloud.ply", cloud);
          WriteJson(dir + "/report.json", {{"input_points", fr.input_points}, {"after_confidence", fr.after_confidence},
                                           {"after_consistency", fr.after_consistency}, {"after_voxel", fr.after_voxel},
                                           {"after_outliers", fr.after_outliers}, {"icp_rejected", fr.icp_rejected}, {"extent", fr.extent}});
        } else if (stage == "mesh") {
          TriangleMesh mesh;
          MeshReport mr;
          if (opt.mesh.method == "grid") {
            mesh = GridMesh(ReadPrediction(PredictionDir(ws, opt)), 0.03);
          } else {
            const PointCloud cloud = ReadPlyCloud(ws.Dir("fuse") + "/cloud.ply");
            mesh = ReconstructSurface(cloud, opt.mesh, &mr);
          }
          WritePly(dir + "/mesh.ply", mesh);
          if (opt.mesh.obj) WriteObj(dir + "/mesh.obj", mesh);
          WriteJson(dir + "/report.json", {{"method", opt.mesh.method}, {"vertices", mesh.vertices.size()}, {"faces", mesh.faces.size()},
                                           {"faces_removed_far", mr.faces_removed_far}, {"faces_removed_long", mr.faces_removed_long},
                                           {"components_removed", mr.components_removed}, {"spacing", mr.spacing}});
        } else if (stage == "export") {
          const auto frames = LoadFrames(frames_dir);
          const Prediction pred = ReadPrediction(PredictionDir(ws, opt));
          const std::string cloud = ws.Dir("fuse") + "/cloud.ply", mesh = ws.Dir("mesh") + "/mesh.ply";
          RunExport(frames_dir, frames, pred, fs::exists(cloud) ? cloud : "", fs::exists(mesh) ? mesh : "", dir, opt.exporter);
        } else if (stage == "eval") {
          const auto frames = LoadFrames(frames_dir);
          const Prediction pred = ReadPrediction(PredictionDir(ws, opt));
          const GroundTruth gt = LoadGroundTruth(opt.eval.gt);
          PointCloud cloud;
          const bool have_cloud = fs::exists(ws.Dir("fuse") + "/cloud.ply");
          if (have_cloud) cloud = ReadPlyCloud(ws.Dir("fuse") + "/cloud.ply");
          std::vector<cv::Mat> images;
          for (const auto& f : frames) images.push_back(f.image);
          EvaluateAll(images, pred, have_cloud ? &cloud : nullptr, gt, opt.eval, dir);
        }
      });
    } catch (const Error& e) {
      ws.MarkFailed(stage, e.what());
      throw;
    }
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ws.MarkDone(stage, key, params, ListStageFiles(ws.Root(), stage), out.seconds);
    out.status = "ran";
    outcomes.push_back(out);
    upstream += "|" + ws.OutputDigest(stage);
  }
  // Stages after --until keep their records but will re-check their keys on the next run.
  return outcomes;
}

}  // namespace dage
