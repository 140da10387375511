// dage: the staged reconstruction executable. The whole command line is here; the stage
// options come from the options model (pipeline/cli_options.h), so none is listed twice.
#include <unistd.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <glog/logging.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdlib>
#include <map>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>

#include "base/error.h"
#include "base/progress.h"
#include "base/threads.h"
#include "datasets/synthetic_scene.h"
#include "pipeline/cli_options.h"
#include "pipeline/commands.h"
#include "pipeline/net_command.h"
#include "pipeline/pipeline.h"
#include "pipeline/stage_registry.h"
#include "pipeline/makespan.h"
#include "pipeline/units.h"

using namespace dage;

namespace {

void OnSigint(int) {
  if (InterruptRequested()) std::_Exit(130);
  RequestInterrupt();
  const char msg[] = "\ndage: interrupt received; stopping at the next frame boundary (Ctrl-C again to abort). Re-run the same command to resume.\n";
  (void)!write(2, msg, sizeof msg - 1);
}

// What a pipeline subcommand collects: the stage options, the run options, a config file.
struct PipelineFlags {
  CliOptionValues values;
  std::string config_file;
};

void AddPipelineFlags(CLI::App* c, PipelineFlags& f, RunOptions& run, const std::vector<OptionSection>& sections) {
  c->add_option("--config-file", f.config_file, "JSON file of option sections (dage options --json writes one); flags override it");
  c->add_option("--from", run.from_stage, "Re-run from this stage on");
  c->add_option("--until", run.until_stage, "Stop after this stage");
  c->add_flag("--dry-run", run.dry_run, "Only print which stages would run");
  c->add_option("--executor", run.executor, "Where units run: local (this process) or slurm (job arrays; the workspace must be on a file system every node sees)")
      ->check(CLI::IsMember({"local", "slurm"}));
  c->add_option("--partition", run.slurm.partition, "Slurm partition (default: the cluster's)");
  c->add_option("--max-parallel", run.slurm.max_parallel, "Slurm: at most this many tasks of one array at once (0: no limit)");
  c->add_option("--slurm-args", run.slurm.extra_args, "More sbatch arguments for every job, e.g. \"--time=2:00:00 --mem=8G\"");
  c->add_option("--slurm-max-attempts", run.slurm.max_attempts, "Slurm: runs of one unit before the run stops")->check(CLI::PositiveNumber);
  c->add_option("--slurm-units-per-task", run.slurm.units_per_task,
                "Slurm: each array task runs this many consecutive units of its phase (fewer tasks when units are short next to the cluster's start latency)")
      ->check(CLI::PositiveNumber);
  f.values.Register(c, sections);
}

void ApplyPipelineFlags(const PipelineFlags& f, const std::vector<OptionSection>& sections) {
  if (!f.config_file.empty()) ApplyConfigFile(f.config_file, sections);
  f.values.Apply(sections);
}

void PrintOutcomes(const std::vector<StageOutcome>& out) {
  for (const auto& o : out) std::printf("%-7s %s\n", o.stage.c_str(), o.status.c_str());
}

// Index of the subcommand in argv (aliases are rewritten after it only), or argc.
std::vector<std::string> SplitCommaList(const std::string& s) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= s.size()) {
    const size_t comma = s.find(',', start);
    const std::string part = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (!part.empty()) out.push_back(part);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

size_t SubcommandIndex(const std::vector<std::string>& args, const CLI::App& app) {
  for (size_t i = 1; i < args.size(); ++i) {
    if (args[i] == "--threads") { ++i; continue; }
    for (const auto* sub : app.get_subcommands([](const CLI::App*) { return true; }))
      if (sub->get_name() == args[i]) return i;
  }
  return args.size();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dage: photos or video in; poses, dense pointmaps, fused cloud, mesh, COLMAP model and accuracy report out"};
  app.set_version_flag("--version", std::string("dage ") + DAGE_VERSION);
  app.require_subcommand(1);
  // Global flags are accepted before or after the subcommand (dage reconstruct ... -v).
  app.fallthrough();
  int verbose = 0, threads = 0;
  app.add_flag("-v,--verbose", verbose, "More output (-vv for debug)");
  app.add_option("--threads", threads, "Worker threads (default: all cores)");

  PipelineOptions opts;
  const std::vector<OptionSection> sections = AllOptionSections(opts);
  RunOptions run;
  std::map<std::string, PipelineFlags> flags_of;  // per subcommand (each binds its own values)

  auto* rec = app.add_subcommand("reconstruct", "Run the whole pipeline on a folder of images or a video");
  std::string input_arg, images_arg;  // set after the config file, which must not override it
  rec->add_option("INPUT", input_arg, "Folder of images or a video file");
  rec->add_option("--images", images_arg, "The images folder (instead of INPUT; with --from-colmap MODEL, COLMAP's image_path)");
  rec->add_option("-o,--output", run.workspace, "Workspace folder")->required();
  AddPipelineFlags(rec, flags_of["reconstruct"], run, sections);

  std::string demo_ws = "dage-demo";
  auto* demo = app.add_subcommand("demo", "Render a synthetic scene, reconstruct it with the classical core, evaluate it");
  demo->add_option("-o,--output", demo_ws, "Workspace folder (default ./dage-demo)");
  AddPipelineFlags(demo, flags_of["demo"], run, sections);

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
  syn->add_option("--trajectory", traj, "orbit | forward | handheld | rotation | loop | figure-eight");
  syn->add_flag("--occluding-wall", so.occluding_wall, "Add a free-standing wall in front of the objects");
  syn->add_option("--texture-strength", so.texture_strength, "Contrast of the surface textures (1 full, 0 flat)")->check(CLI::Range(0.0, 1.0));
  syn->add_option("--arc", so.orbit_arc_deg, "Degrees of orbit the frames cover (330 with 12 frames: a ring at 30 degree steps)");
  std::string synth_lens_model = "PINHOLE", second_size;
  syn->add_option("--camera-model", synth_lens_model, "Lens model: PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
  syn->add_option("--lens", so.distortion_params, "The lens coefficients (k1 | k1 k2 | k1 k2 p1 p2)")->delimiter(',');
  syn->add_option("--second-camera-every", so.second_camera_every, "Every N-th frame is taken by a second camera (0: one camera)");
  syn->add_option("--second-size", second_size, "The second camera's image size, WxH");
  syn->add_option("--second-focal", so.second_focal, "The second camera's focal length in pixels");
  syn->add_option("--second-lens", so.second_distortion_params, "The second camera's lens coefficients (same model)")->delimiter(',');

  // One subcommand per stage, on an existing workspace: options start from what the workspace
  // recorded, and flags change them.
  std::string stage_ws, eval_cloud, eval_out;
  std::map<std::string, CLI::App*> stage_cmds;
  for (const std::string& s : StageNames()) {
    auto* c = app.add_subcommand(s, "Run the " + s + " stage on a workspace");
    if (s == "ingest") {
      c->add_option("INPUT", input_arg, "Folder of images or a video")->required();
      c->add_option("-o,--output", stage_ws, "Workspace folder")->required();
    } else if (s == "eval") {
      // A workspace, or with --cloud any point cloud or mesh file scored against --gt-scan.
      c->add_option("WS", stage_ws, "Workspace folder");
      c->add_option("--cloud", eval_cloud, "Score this PLY/STL cloud or mesh against --gt-scan instead of a workspace");
      c->add_option("-o,--output", eval_out, "Output folder for --cloud (summary.json, error clouds, report.html)");
    } else {
      c->add_option("WS", stage_ws, "Workspace folder")->required();
    }
    AddPipelineFlags(c, flags_of[s], run, sections);
    stage_cmds[s] = c;
  }
  bool options_json = false;
  auto* options_cmd = app.add_subcommand("options", "List every stage option with its default, unit and help");
  options_cmd->add_flag("--json", options_json, "Print a config file of the defaults instead (for --config-file)");

  std::string unit_ws, unit_stage, unit_name;
  auto* run_unit = app.add_subcommand("run-unit", "Run units of a stage planned in a workspace (what each Slurm task runs)");
  run_unit->add_option("WS", unit_ws, "Workspace folder")->required();
  run_unit->add_option("STAGE", unit_stage, "Stage name")->required();
  run_unit->add_option("UNIT", unit_name, "PHASE:INDEX (e.g. photometric:3), PHASE:FIRST-LAST (those units in turn), plan (the stage's key, once the stages before it are done) or finish (its Run and commit)")->required();

  std::string makespan_ws, makespan_nodes = "1,4,16,64";
  MakespanOptions makespan;
  auto* makespan_cmd = app.add_subcommand("makespan", "Project a run's makespan on N nodes from its measured unit times");
  makespan_cmd->add_option("WS", makespan_ws, "Workspace of a finished run")->required();
  makespan_cmd->add_option("--images", makespan.images, "Project to this many images (0: as measured)");
  makespan_cmd->add_option("--nodes", makespan_nodes, "Comma-separated node counts");
  makespan_cmd->add_option("--cores-per-node", makespan.cores_per_node, "Cores of each node (0: as the measuring machine)");
  makespan_cmd->add_option("--serial-exponent", makespan.serial_exponent, "One-unit phases grow as (images ratio)^this");
  makespan_cmd->add_option("--units-per-task", makespan.units_per_task, "Units of a many-unit phase run by one task, as --slurm-units-per-task")
      ->check(CLI::PositiveNumber);
  makespan_cmd->add_option("--job-latency", makespan.job_latency, "Seconds from a job becoming runnable to its unit starting, added to every task (negative: measured from the run)");

  DageNetFlags net_flags;
  auto* net = app.add_subcommand("net", "Run the DAGE network on images and dump its named intermediates");
  AddDageNetOptions(net, net_flags);

  std::vector<std::string> args(argv, argv + argc);
  const size_t sub = SubcommandIndex(args, app);
  const bool rewrite = sub < args.size() && args[sub] != "net" && args[sub] != "synth" && args[sub] != "options" && args[sub] != "run-unit" &&
                       args[sub] != "makespan";
  if (rewrite) args = RewriteAliases(args, sub + 1);
  std::vector<char*> cargs;
  for (auto& a : args) cargs.push_back(a.data());
  try {
    app.parse(int(cargs.size()), cargs.data());
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // Third-party logs stay quiet unless asked for: Ceres (glog) at -vv, OpenCV's at -vv.
  FLAGS_minloglevel = verbose >= 2 ? 0 : 2;
  FLAGS_logtostderr = true;
  google::InitGoogleLogging(argv[0]);
  cv::utils::logging::setLogLevel(verbose >= 2 ? cv::utils::logging::LOG_LEVEL_INFO : cv::utils::logging::LOG_LEVEL_SILENT);
  spdlog::set_default_logger(spdlog::stderr_color_mt("dage"));
  spdlog::set_pattern("%^%l%$: %v");
  spdlog::set_level(verbose >= 2 ? spdlog::level::debug : verbose == 1 ? spdlog::level::info : spdlog::level::warn);
  Progress::SetEnabled(verbose > 0 || ::isatty(2));
  // Inside a Slurm allocation the CPUs it grants, not the node's.
  if (threads == 0 && std::getenv("SLURM_CPUS_PER_TASK")) threads = std::atoi(std::getenv("SLURM_CPUS_PER_TASK"));
  SetWorkerThreads(threads);
  std::signal(SIGINT, OnSigint);
  try {
    if (*options_cmd) {
      if (options_json) std::printf("%s\n", OptionsToJson(sections).dump(1).c_str());
      else std::printf("%s", ListOptions(sections).c_str());
      return 0;
    }
    if (*rec) {
      ApplyPipelineFlags(flags_of["reconstruct"], sections);
      if (!input_arg.empty() && !images_arg.empty() && input_arg != images_arg)
        Fail("--images", "and INPUT name different folders", "give the images once");
      if (input_arg.empty()) input_arg = images_arg;
      if (input_arg.empty()) Fail("INPUT", "dage reconstruct needs the images", "give a folder of images or a video (or --images DIR)");
      opts.ingest.input = input_arg;
      const auto out = RunPipeline(opts, run);
      PrintOutcomes(out);
      if (!run.dry_run) std::printf("%s", SummariseWorkspace(run.workspace).c_str());
      return 0;
    }
    if (*demo) {
      ApplyPipelineFlags(flags_of["demo"], sections);
      return RunDemo(demo_ws, opts, run);
    }
    if (*syn) {
      so.trajectory = ParseTrajectory(traj);
      try {
        so.distortion = DistortionModelFromColmapName(synth_lens_model);
      } catch (const std::invalid_argument& e) {
        Fail("--camera-model", e.what(), "use PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
      }
      if (!second_size.empty() && std::sscanf(second_size.c_str(), "%dx%d", &so.second_width, &so.second_height) != 2)
        Fail("--second-size", "'" + second_size + "' is not WxH", "give e.g. 480x360");
      RunSynth(synth_out, so);
      std::printf("synthetic scene written to %s\n", synth_out.c_str());
      return 0;
    }
    if (*net) return RunDageNet(net_flags);
    if (*run_unit) return RunUnitCommand(unit_ws, unit_stage, unit_name);
    if (*makespan_cmd) {
      for (const std::string& n : SplitCommaList(makespan_nodes)) makespan.nodes.push_back(std::stoi(n));
      std::printf("%s", ProjectMakespan(makespan_ws, makespan).c_str());
      return 0;
    }
    for (auto& [s, c] : stage_cmds) {
      if (!*c) continue;
      if (s == "eval" && !eval_cloud.empty()) {
        ApplyPipelineFlags(flags_of[s], sections);
        if (eval_out.empty()) Fail("-o", "dage eval --cloud needs an output folder", "pass -o DIR");
        return RunEvalCloud(eval_cloud, opts.eval, eval_out);
      }
      if (s == "eval" && stage_ws.empty()) Fail("WS", "dage eval needs a workspace (or --cloud FILE)", "pass the workspace folder");
      if (s != "ingest") LoadRecordedOptions(stage_ws, opts);
      ApplyPipelineFlags(flags_of[s], sections);
      if (!input_arg.empty()) opts.ingest.input = input_arg;
      run.workspace = stage_ws;
      run.from_stage = s;
      run.until_stage = s;
      run.reuse_earlier_stages = true;
      if (s == "eval" && opts.eval.gt.empty() && opts.eval.gt_scan.empty())
        Fail("--gt", "dage eval needs the ground truth", "pass --gt SPEC and/or --gt-scan SCAN");
      PrintOutcomes(RunPipeline(opts, run));
      if (!run.dry_run) std::printf("%s", SummariseWorkspace(stage_ws).c_str());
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
