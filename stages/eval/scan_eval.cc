#include "stages/eval/scan_eval.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <sstream>

#include "base/error.h"
#include "export/ply_io.h"
#include "fusion/cloud_ops.h"
#include "stages/eval/report.h"
#include "stages/eval/scan_alignment.h"
#include "stages/eval/scan_io.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

nlohmann::json SimJson(const Sim3& T) {
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) m.push_back({T.s * T.R(r, 0), T.s * T.R(r, 1), T.s * T.R(r, 2), T.t(r)});
  m.push_back({0, 0, 0, 1});
  return m;
}

// The points of c alone, coloured by distance.
PointCloud ColouredByDistance(const PointCloud& c, const std::vector<float>& d, double max) {
  PointCloud o;
  o.points = c.points;
  ColourByDistance(o, d, max);
  return o;
}

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string w;
  while (std::getline(in, w, ',')) {
    w.erase(0, w.find_first_not_of(" \t"));
    w.erase(w.find_last_not_of(" \t") + 1);
    if (!w.empty()) out.push_back(w);
  }
  return out;
}

}  // namespace

std::vector<double> ParseNumberList(const std::string& text, const std::string& option) {
  std::vector<double> v;
  for (const std::string& w : Split(text)) {
    size_t used = 0;
    double x = 0;
    try {
      x = std::stod(w, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != w.size() || !(x > 0) || !std::isfinite(x)) Fail(option, "has \"" + w + "\", not a positive number", "give comma-separated distances, e.g. 0.01,0.02,0.05");
    v.push_back(x);
  }
  return v;
}

ScanEvalResult EvaluateAgainstScan(const PointCloud& recon_in, const Sim3& init, const std::string& init_method, const EvalOptions& opt,
                                   const std::string& out_dir) {
  ScanEvalResult r;
  auto last = std::chrono::steady_clock::now();
  auto lap = [&last](const char* what) {
    const auto now = std::chrono::steady_clock::now();
    spdlog::debug("scan eval: {} {:.2f} s", what, std::chrono::duration<double>(now - last).count());
    last = now;
  };
  const PointCloud scan = LoadScanPoints(opt.gt_scan, opt.scan_mesh_samples);
  lap("scan read");
  if (recon_in.size() < 3) Fail("fuse/cloud.ply", "has fewer than 3 points to score against the scan", "check the fuse stage's output");
  CropVolume crop;
  const bool have_crop = !opt.crop.empty();
  if (have_crop) crop = ReadCropVolume(opt.crop);
  const double diag = BoundingDiagonal(scan.points);
  std::vector<double> taus = ParseNumberList(opt.tnt_tau, "--Eval.tnt_tau");
  if (taus.empty()) taus.push_back(opt.fscore_threshold > 0 ? opt.fscore_threshold : 0.005 * diag);
  std::vector<double> tolerances = ParseNumberList(opt.tolerances, "--Eval.tolerances");
  if (tolerances.empty())
    for (double f : {0.001, 0.002, 0.005, 0.01, 0.02, 0.05}) tolerances.push_back(f * diag);
  std::vector<std::string> protocols = Split(opt.protocols);
  for (const auto& p : protocols)
    if (p != "tnt" && p != "dtu" && p != "eth3d") Fail("--Eval.protocols", "names \"" + p + "\"", "use tnt, dtu and/or eth3d");
  auto has = [&](const char* p) { return std::find(protocols.begin(), protocols.end(), p) != protocols.end(); };
  const bool run_dtu = has("dtu") || !opt.dtu_obs_mask.empty();
  r.units = opt.units.empty() ? "scene units" : opt.units;

  // Alignment.
  std::vector<IcpStageReport> stages;
  ScanAlignmentOutcome outcome;
  r.recon_to_scan = init;
  if (opt.scan_icp) {
    ScanAlignmentOptions ao;
    ao.tau = taus[0];
    r.recon_to_scan = RefineAlignmentToScan(recon_in, scan, init, have_crop ? &crop : nullptr, ao, &stages, &outcome);
    if (!outcome.refinement_kept && outcome.initial_fscore - outcome.refined_fscore > 0.01)
      spdlog::warn("eval: ICP to the scan lowered the F-score at 2 tau ({:.3f} -> {:.3f}); the initial alignment is kept (a --crop around the "
                   "scanned object helps)", outcome.initial_fscore, outcome.refined_fscore);
  }
  lap("alignment");
  const PointCloud recon = Transformed(recon_in, r.recon_to_scan);
  nlohmann::json& s = r.summary;
  s["file"] = opt.gt_scan;
  s["units"] = r.units;
  s["scan_points"] = scan.size();
  s["scan_diagonal"] = diag;
  s["recon_points"] = recon.size();
  s["crop"] = have_crop ? nlohmann::json(opt.crop) : nlohmann::json(nullptr);
  nlohmann::json al = {{"initial", init_method}, {"initial_transform", SimJson(init)}, {"transform", SimJson(r.recon_to_scan)},
                       {"scale", r.recon_to_scan.s}};
  if (opt.scan_icp) {
    al["refinement"] = "Tanks and Temples: ICP point-to-point with scale, 20 iterations per stage";
    al["refinement_kept"] = outcome.refinement_kept;
    al["fscore_2tau_initial"] = outcome.initial_fscore;
    al["fscore_2tau_refined"] = outcome.refined_fscore;
    for (const auto& st : stages)
      al["icp_stages"].push_back({{"voxel", st.voxel}, {"max_correspondence", st.max_correspondence}, {"recon_points", st.recon_points},
                                  {"scan_points", st.scan_points}, {"inlier_share", st.inlier_share}, {"inlier_rmse", st.inlier_rmse}});
  } else {
    al["refinement"] = "none";
  }
  s["alignment"] = al;

  // Tanks and Temples, one block per tau.
  for (double tau : taus) r.tnt.push_back(ScoreTanksAndTemples(recon, scan, have_crop ? &crop : nullptr, tau));
  if (has("tnt")) {
    for (const auto& t : r.tnt)
      s["tanks_and_temples"].push_back({{"protocol", "Tanks and Temples (crop, voxel tau/2, precision/recall/F at tau)"}, {"tau", t.tau},
                                        {"voxel", t.voxel}, {"precision", t.precision}, {"recall", t.recall}, {"fscore", t.fscore},
                                        {"recon_points", t.recon.size()}, {"scan_points", t.scan.size()},
                                        {"curve", {{"distance", t.curve_distance}, {"precision", t.curve_precision}, {"recall", t.curve_recall}}}});
  }
  lap("Tanks and Temples");
  r.recon_distance = r.tnt[0].recon_distance;
  r.scan_distance = r.tnt[0].scan_distance;

  if (has("eth3d")) {
    // On the first tau's down-sampled clouds: an even density, so dense regions do not dominate.
    r.eth3d = ScoreEth3d(r.recon_distance, r.scan_distance, tolerances);
    for (const auto& e : r.eth3d)
      s["eth3d"].push_back({{"protocol", "ETH3D-style accuracy/completeness/F1 at a tolerance (no visibility masking)"}, {"tolerance", e.tolerance},
                            {"accuracy", e.accuracy}, {"completeness", e.completeness}, {"f1", e.f1}, {"voxel", r.tnt[0].voxel}});
  }
  if (run_dtu) {
    DtuObservationMask mask;
    Eigen::Vector4d plane;
    if (!opt.dtu_obs_mask.empty()) mask = ReadDtuObservationMask(opt.dtu_obs_mask);
    if (!opt.dtu_plane.empty()) plane = ReadDtuPlane(opt.dtu_plane);
    const DtuScore d = ScoreDtu(recon, scan, opt.dtu_obs_mask.empty() ? nullptr : &mask, opt.dtu_plane.empty() ? nullptr : &plane, opt.dtu_spacing,
                                opt.dtu_max_distance);
    s["dtu"] = {{"protocol", "DTU MVS (thinned to spacing, mean distances under max_distance, overall = mean)"},
                {"spacing", d.spacing}, {"max_distance", d.max_distance}, {"accuracy", d.accuracy}, {"completeness", d.completeness},
                {"overall", d.overall}, {"recon_points", d.recon_points}, {"scan_points", d.scan_points},
                {"recon_points_scored", d.recon_points_scored}, {"scan_points_scored", d.scan_points_scored},
                {"obs_mask", opt.dtu_obs_mask.empty() ? nlohmann::json(nullptr) : nlohmann::json(opt.dtu_obs_mask)},
                {"plane", opt.dtu_plane.empty() ? nlohmann::json(nullptr) : nlohmann::json(opt.dtu_plane)}};
  }

  lap("DTU and ETH3D");
  // Error clouds: the first tau's down-sampled clouds, coloured 0 .. 3 tau (as the toolbox's
  // precision.ply / recall.ply), with the distance as a scalar field.
  r.colour_max = 3 * taus[0];
  r.recon_coloured = ColouredByDistance(r.tnt[0].recon, r.recon_distance, r.colour_max);
  r.scan_coloured = ColouredByDistance(r.tnt[0].scan, r.scan_distance, r.colour_max);
  fs::create_directories(out_dir);
  WritePlyWithScalar(out_dir + "/recon_error.ply", r.recon_coloured, "distance", r.recon_distance);
  WritePlyWithScalar(out_dir + "/scan_error.ply", r.scan_coloured, "distance", r.scan_distance);
  s["error_clouds"] = {{"recon", "recon_error.ply"}, {"scan", "scan_error.ply"}, {"colour_max", r.colour_max},
                       {"colour_map", "dage false colour, 0 (blue) to colour_max (red)"}};
  spdlog::info("eval: scan {} points, tau {:.4g} {}: precision {:.3f}, recall {:.3f}, F {:.3f}", scan.size(), taus[0], r.units,
               r.tnt[0].precision, r.tnt[0].recall, r.tnt[0].fscore);
  return r;
}

}  // namespace dage
