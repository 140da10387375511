// dage: the staged reconstruction executable.
#include <omp.h>
#include <unistd.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <glog/logging.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <opencv2/core.hpp>

#include "datasets/synthetic_scene.h"
#include "pipeline/commands.h"
#include "pipeline/pipeline.h"
#include "pipeline/progress.h"
#include "scene/error.h"
#include "scene/json_utils.h"
#include "stages/core/dage_net_command.h"

using namespace dage;

namespace {

void OnSigint(int) {
  if (InterruptRequested()) std::_Exit(130);
  RequestInterrupt();
  const char msg[] = "\ndage: interrupt received; stopping at the next frame boundary (Ctrl-C again to abort). Re-run the same command to resume.\n";
  (void)!write(2, msg, sizeof msg - 1);
}

Intrinsics ParseIntrinsics(const std::string& s) {
  // "fx,fy,cx,cy" or a file holding those four numbers (optionally "W H" after them).
  std::string text = s;
  if (s.find(',') == std::string::npos) {
    std::ifstream f(s);
    if (!f) Fail(s, "cannot open intrinsics file", "give fx,fy,cx,cy or a file with those four numbers");
    std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    text = all;
  }
  for (char& c : text)
    if (c == ',') c = ' ';
  std::istringstream is(text);
  Intrinsics in;
  if (!(is >> in.fx >> in.fy >> in.cx >> in.cy)) Fail(s, "needs four numbers fx fy cx cy", "give --intrinsics fx,fy,cx,cy");
  if (!(in.fx > 0) || !(in.fy > 0)) Fail(s, "has a non-positive focal length", "focal lengths must be positive");
  in.width = 0;
  in.height = 0;
  return in;
}

struct Flags {
  PipelineOptions p;
  std::string camera = "shared";
  std::string intrinsics;
  int verbose = 0;
  int threads = 0;
  bool sparse_only = false;
};

void AddReconstructOptions(CLI::App* c, Flags& f, bool with_input) {
  if (with_input) c->add_option("INPUT", f.p.input, "Folder of images or a video file")->required();
  c->add_option("--core", f.p.core, "Core: classical (default, weights-free) or dage");
  c->add_option("--from", f.p.from_stage, "Re-run from this stage on");
  c->add_option("--until", f.p.until_stage, "Stop after this stage");
  c->add_option("--every", f.p.ingest.every, "Keep every N-th frame");
  c->add_option("--glob", f.p.ingest.glob, "Keep only input files whose names match this pattern");
  c->add_option("--max-frames", f.p.ingest.max_frames, "Use at most N frames");
  c->add_option("--max-pixels", f.p.ingest.max_pixels, "Refuse images with more pixels than this");
  c->add_flag("--skip-bad", f.p.ingest.skip_bad, "Skip unreadable images instead of failing");
  c->add_option("--camera", f.camera, "shared (default) or per-frame intrinsics")->check(CLI::IsMember({"shared", "per-frame"}));
  c->add_option("--intrinsics", f.intrinsics, "Known intrinsics fx,fy,cx,cy (pixels, original resolution) or a file; kept fixed");
  c->add_option("--max-features", f.p.classical.features.max_features, "SIFT features per image");
  c->add_option("--sift-contrast", f.p.classical.features.contrast_threshold, "SIFT contrast threshold (lower: more features on weak texture)");
  c->add_option("--min-inliers", f.p.classical.matching.min_inliers, "Verified inliers needed to keep an image pair");
  c->add_option("--matching", f.p.classical.matching.mode, "auto | exhaustive | sequential")->check(CLI::IsMember({"auto", "exhaustive", "sequential"}));
  c->add_option("--window", f.p.classical.matching.sequential_window, "Sequential matching window (frames)");
  c->add_flag("--fixed-principal-point{false}", f.p.classical.mapper.refine_principal_point, "Keep cx, cy at the image centre (default: refined in the final bundle adjustment)");
  c->add_flag("--sparse-only", f.sparse_only, "Classical core: skip PatchMatch stereo");
  c->add_option("--mvs-scale", f.p.classical.mvs.scale, "Depth-map resolution as a fraction of the input");
  c->add_option("--mvs-min-views", f.p.classical.mvs.geom_min_consistent, "PatchMatch: other views that must agree on a depth");
  c->add_option("--mvs-rel-depth", f.p.classical.mvs.geom_max_rel_depth, "PatchMatch: relative depth agreement for the consistency vote");
  c->add_option("--mvs-top-k", f.p.classical.mvs.top_k_sources, "PatchMatch: cost = mean of the k best sources");
  c->add_option("--mvs-max-cost", f.p.classical.mvs.ncc_cost_max, "PatchMatch: largest 1 - NCC kept");
  c->add_option("--mvs-iterations", f.p.classical.mvs.iterations, "PatchMatch iterations (photometric pass)");
  c->add_option("--mvs-speckle", f.p.classical.mvs.speckle_max_area_px, "PatchMatch: drop depth regions smaller than this (pixels at 640x480; 0: off)");
  c->add_option("--mvs-geom-iterations", f.p.classical.mvs.geom_iterations, "PatchMatch geometric-consistency pass iterations (0: off)");
  c->add_option("--weights", f.p.dage.weights, "DAGE checkpoint (.safetensors)");
  c->add_option("--config", f.p.dage.config, "DAGE configuration JSON");
  c->add_option("--section", f.p.dage.section, "Configuration section (full | tiny)");
  c->add_option("--hr-tokens", f.p.dage.hr_tokens, "DAGE high-resolution token budget");
  c->add_option("--device", f.p.dage.device, "cpu | cuda");
  c->add_flag("--refine", f.p.refine, "Run the bundle-adjustment refine stage");
  c->add_flag("--refine-focal", f.p.refine_opt.refine_focal, "Refine: also adjust the focal length");
  c->add_flag("--free-scale", f.p.refine_opt.free_scale, "Refine: let the scene scale move");
  c->add_option("--conf", f.p.fuse.conf_threshold, "Fuse: absolute confidence threshold");
  c->add_option("--conf-percentile", f.p.fuse.conf_percentile, "Fuse: drop this percentile of confidence per frame");
  c->add_option("--masks", f.p.fuse.mask_dir, "Fuse: folder of mask images NAME.png (0 = drop)");
  c->add_option("--min-views", f.p.fuse.min_consistent_views, "Fuse: other frames that must agree on a point");
  c->add_flag("--icp", f.p.fuse.icp, "Fuse: point-to-plane ICP of each frame");
  c->add_option("--voxel", f.p.fuse.voxel_size_rel, "Fuse: voxel size as a fraction of the extent");
  c->add_option("--mesh", f.p.mesh.method, "poisson | advancing-front | scale-space | grid | none")
      ->check(CLI::IsMember({"poisson", "advancing-front", "scale-space", "grid", "none"}));
  c->add_flag("--obj", f.p.mesh.obj, "Mesh: also write mesh.obj");
  c->add_option("--format", f.p.exporter.formats, "Export formats: colmap-bin,colmap-txt,dense,ply,bundler,glb");
  c->add_option("--camera-model", f.p.exporter.camera_model, "COLMAP camera model")
      ->check(CLI::IsMember({"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV"}));
  c->add_option("--max-points", f.p.exporter.max_points, "Export: at most this many 3D points");
  c->add_flag("--keep-single-view", f.p.exporter.keep_single_view, "Export: keep points seen by one frame");
  c->add_option("--gt", f.p.eval.gt, "Ground truth for the eval stage (folder or file)");
  c->add_flag("--metric", f.p.eval.metric, "Eval: SE(3) instead of Sim(3) alignment");
}

void Finish(Flags& f) {
  f.p.classical.per_frame_camera = f.p.ingest.per_frame_camera = (f.camera == "per-frame");
  f.p.exporter.per_frame_cameras = f.p.classical.per_frame_camera;
  if (!f.intrinsics.empty()) f.p.classical.known_intrinsics = ParseIntrinsics(f.intrinsics);
  if (f.sparse_only) f.p.classical.dense = false;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dage: photos or video in; poses, dense pointmaps, fused cloud, mesh, COLMAP model and accuracy report out"};
  app.set_version_flag("--version", std::string("dage ") + DAGE_VERSION);
  app.require_subcommand(1);
  Flags f;
  app.add_flag("-v,--verbose", f.verbose, "More output (-vv for debug)");
  app.add_option("--threads", f.threads, "Worker threads (default: all cores)");

  auto* rec = app.add_subcommand("reconstruct", "Run the whole pipeline on a folder of images or a video");
  AddReconstructOptions(rec, f, true);
  rec->add_option("-o,--output", f.p.workspace, "Workspace folder")->required();

  std::string demo_ws = "dage-demo";
  auto* demo = app.add_subcommand("demo", "Render a synthetic scene, reconstruct it with the classical core, evaluate it");
  demo->add_option("-o,--output", demo_ws, "Workspace folder (default ./dage-demo)");
  AddReconstructOptions(demo, f, false);

  std::string synth_out;
  SyntheticOptions so;
  std::string traj = "orbit";
  auto* syn = app.add_subcommand("synth", "Write a synthetic scene with exact ground truth");
  syn->add_option("-o,--output", synth_out, "Output folder")->required();
  syn->add_option("--frames", so.num_frames, "Frame count");
  syn->add_option("--width", so.width, "Width in pixels");
  syn->add_option("--height", so.height, "Height in pixels");
  syn->add_option("--seed", so.seed, "Random seed");
  syn->add_option("--focal", so.focal, "Focal length in pixels");
  syn->add_option("--trajectory", traj, "orbit | forward | handheld");
  syn->add_flag("--occluding-wall", so.occluding_wall, "Add a free-standing wall in front of the objects");

  // One subcommand per stage, on an existing workspace.
  std::string stage_ws;
  std::map<std::string, CLI::App*> stage_cmds;
  for (const std::string s : {"ingest", "core", "refine", "fuse", "mesh", "export", "eval"}) {
    auto* c = app.add_subcommand(s, "Run the " + s + " stage on a workspace");
    if (s == "ingest") {
      c->add_option("INPUT", f.p.input, "Folder of images or a video")->required();
      c->add_option("-o,--output", stage_ws, "Workspace folder")->required();
    } else {
      c->add_option("WS", stage_ws, "Workspace folder")->required();
    }
    AddReconstructOptions(c, f, false);
    stage_cmds[s] = c;
  }
  DageNetFlags net_flags;
  auto* net = app.add_subcommand("net", "Run the DAGE network on images and dump its named intermediates");
  AddDageNetOptions(net, net_flags);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // Ceres logs through glog: quiet unless -vv (its warnings are about recoverable solver steps).
  FLAGS_minloglevel = f.verbose >= 2 ? 0 : 2;
  FLAGS_logtostderr = true;
  google::InitGoogleLogging(argv[0]);
  spdlog::set_default_logger(spdlog::stderr_color_mt("dage"));
  spdlog::set_pattern("%^%l%$: %v");
  spdlog::set_level(f.verbose >= 2 ? spdlog::level::debug : f.verbose == 1 ? spdlog::level::info : spdlog::level::warn);
  Progress::SetEnabled(f.verbose > 0 || ::isatty(2));
  if (f.threads > 0) {
    omp_set_num_threads(f.threads);
    cv::setNumThreads(f.threads);
  }
  std::signal(SIGINT, OnSigint);
  try {
    Finish(f);
    if (*rec) {
      const auto out = RunPipeline(f.p);
      for (const auto& o : out) std::printf("%-7s %s\n", o.stage.c_str(), o.status.c_str());
      std::printf("%s", SummariseWorkspace(f.p.workspace).c_str());
      return 0;
    }
    if (*demo) return RunDemo(demo_ws, f.p);
    if (*syn) {
      so.trajectory = ParseTrajectory(traj);
      RunSynth(synth_out, so);
      std::printf("synthetic scene written to %s\n", synth_out.c_str());
      return 0;
    }
    if (*net) return RunDageNet(net_flags);
    for (auto& [s, c] : stage_cmds) {
      if (!*c) continue;
      f.p.workspace = stage_ws;
      f.p.from_stage = s;
      f.p.until_stage = s;
      f.p.reuse_earlier_stages = true;
      if (s == "export" && f.p.exporter.formats.empty()) f.p.exporter.formats = "colmap-bin,colmap-txt,ply";
      if (s == "eval" && f.p.eval.gt.empty()) Fail("--gt", "dage eval needs the ground truth", "pass --gt SPEC");
      RunPipeline(f.p);
      std::printf("%s", SummariseWorkspace(stage_ws).c_str());
      return 0;
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "dage: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dage: error: %s\n", e.what());
    return 3;
  }
  return 0;
}
