#include "pipeline/commands.h"

#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <sstream>

#include "pipeline/pipeline.h"
#include "base/error.h"
#include "scene/json_utils.h"
#include "stages/eval/eval.h"

namespace dage {
namespace fs = std::filesystem;

void RunSynth(const std::string& out_dir, const SyntheticOptions& opt) {
  const SyntheticScene sc = GenerateSyntheticScene(opt);
  WriteSyntheticScene(sc, out_dir);
}

namespace {
// One line per scan protocol result.
std::string ScanLines(const nlohmann::json& sc) {
  std::ostringstream s;
  const std::string u = sc.value("units", std::string("scene units"));
  for (const auto& t : sc.value("tanks_and_temples", nlohmann::json::array()))
    s << "scan (Tanks and Temples, tau " << t.value("tau", 0.0) << " " << u << "): precision " << t.value("precision", 0.0) << ", recall "
      << t.value("recall", 0.0) << ", F-score " << t.value("fscore", 0.0) << "\n";
  if (sc.contains("dtu"))
    s << "scan (DTU): accuracy " << sc["dtu"].value("accuracy", 0.0) << " " << u << ", completeness " << sc["dtu"].value("completeness", 0.0) << " " << u
      << ", overall " << sc["dtu"].value("overall", 0.0) << " " << u << "\n";
  for (const auto& t : sc.value("eth3d", nlohmann::json::array()))
    s << "scan (ETH3D-style, tolerance " << t.value("tolerance", 0.0) << " " << u << "): accuracy " << t.value("accuracy", 0.0) << ", completeness "
      << t.value("completeness", 0.0) << ", F1 " << t.value("f1", 0.0) << "\n";
  return s.str();
}
}  // namespace

int RunEvalCloud(const std::string& cloud, const EvalOptions& opt, const std::string& out_dir) {
  const nlohmann::json j = EvaluateCloudFile(cloud, opt, out_dir);
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(4);
  s << ScanLines(j["scan"]) << "outputs:\n";
  for (const char* p : {"summary.json", "report.html", "recon_error.ply", "scan_error.ply"}) s << "  " << out_dir << "/" << p << "\n";
  std::printf("%s", s.str().c_str());
  return 0;
}

std::string SummariseWorkspace(const std::string& ws) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(4);
  const std::string core = ws + "/core/report.json";
  if (fs::exists(core)) {
    const auto j = ReadJsonFile(core);
    if (j.contains("registered")) {
      s << "registered frames: " << j["registered"].get<int>();
      if (j.contains("unregistered") && !j["unregistered"].empty()) s << " (left out: " << j["unregistered"].dump() << ")";
      s << "\n";
    }
  }
  const std::string ev = ws + "/eval/summary.json";
  if (fs::exists(ev)) {
    const auto j = ReadJsonFile(ev);
    if (j.contains("poses")) {
      const auto& p = j["poses"];
      s << "poses: " << p.value("registered", 0) << "/" << p.value("total", 0) << " registered, ATE RMSE " << p.value("ate_rmse", 0.0)
        << " (" << 100.0 * p.value("ate_rmse_rel_extent", 0.0) << " % of extent), mean rotation error " << p.value("rotation_error_mean_deg", 0.0) << " deg\n";
    }
    if (j.contains("cloud")) {
      const auto& c = j["cloud"];
      s << "cloud: accuracy " << c.value("accuracy_mean", 0.0) << ", completeness " << c.value("completeness_mean", 0.0) << ", F-score "
        << c.value("fscore", 0.0) << " @ " << c.value("fscore_threshold", 0.0) << ", normal consistency " << c.value("normal_consistency", 0.0) << "\n";
    }
    if (j.contains("scan")) s << ScanLines(j["scan"]);
    if (j.contains("depth")) {
      const auto& d = j["depth"];
      s << "depth: AbsRel " << d.value("abs_rel", 0.0) << ", delta<1.25 " << d.value("delta", 0.0) << ", coverage " << d.value("coverage", 0.0) << "\n";
    }
  }
  s << "outputs:\n";
  for (const char* p : {"fuse/cloud.ply", "mesh/mesh.ply", "export/sparse/0", "export/dense", "export/model.ply", "eval/summary.json", "eval/report.html"})
    if (fs::exists(ws + "/" + p)) s << "  " << ws << "/" << p << "\n";
  return s.str();
}

int RunDemo(const std::string& ws, PipelineOptions opt, const RunOptions& run_in) {
  const std::string scene = ws + "/scene";
  if (!fs::exists(scene + "/cameras.json")) {
    std::fprintf(stderr, "demo: rendering a synthetic scene (12 frames, 640x480) into %s\n", scene.c_str());
    SyntheticOptions so;
    so.num_frames = 12;
    RunSynth(scene, so);
  }
  opt.ingest.input = scene + "/images";
  RunOptions run = run_in;
  run.workspace = ws;
  if (opt.eval.gt.empty()) opt.eval.gt = scene;
  // The scene's visible surface samples stand in for a reference scan (Tanks and Temples and
  // ETH3D-style scores, error clouds); metres.
  if (opt.eval.gt_scan.empty()) opt.eval.gt_scan = scene + "/gt_points.ply";
  if (opt.eval.units.empty()) opt.eval.units = "m";
  if (opt.exporter.formats == "colmap-bin,colmap-txt,ply") opt.exporter.formats = "colmap-bin,colmap-txt,dense,ply,bundler,glb";
  // A first run should finish in about a minute on two cores: full resolution gets the geometric
  // pass only (its photometric iteration costs ~0.8 s per 640x480 frame for about one point more
  // depth coverage).
  PatchMatchOptions& mvs = opt.core.classical.mvs;
  if (mvs.finest_iterations == PatchMatchOptions{}.finest_iterations) mvs.finest_iterations = 0;
  std::fprintf(stderr, "demo: reconstructing with the %s core\n", opt.core.type.c_str());
  const auto outcomes = RunPipeline(opt, run);
  std::printf("dage demo: %s\n", ws.c_str());
  for (const auto& o : outcomes) std::printf("  %-7s %s%s\n", o.stage.c_str(), o.status.c_str(), o.seconds > 0 ? (" (" + std::to_string(int(o.seconds + 0.5)) + " s)").c_str() : "");
  std::printf("%s", SummariseWorkspace(ws).c_str());
  return 0;
}

}  // namespace dage
