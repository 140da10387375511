#include "stages/core/core_stage.h"

#include <algorithm>

#include "base/error.h"
#include "base/json_file.h"
#include "base/stage.h"
#include "base/threads.h"
#include "datasets/intrinsics_spec.h"
#include "datasets/loaders.h"
#include "export/frames_io.h"
#include "export/prediction_io.h"
#include "stages/core/chunks/chunked_run.h"
#include "stages/core/classical/classical_core.h"
#include "stages/core/classical_units.h"
#include "stages/core/dage_core.h"

namespace dage {
namespace {

// Camera-to-world pose of every frame from a model or dataset folder (spec), matched by name.
std::vector<Pose> KnownPosesOf(const std::vector<Frame>& frames, const GroundTruth& gt, const std::string& spec) {
  std::vector<Pose> out;
  for (const auto& f : frames) {
    const int k = gt.Find(f.name);
    if (k < 0) Fail(spec, "has no pose for frame " + f.name, "give a model that holds every input image (same names)");
    out.push_back(gt.poses[k]);
  }
  return out;
}

class CoreStage : public Stage {
 public:
  explicit CoreStage(CoreOptions& o) : o_(o) {}
  std::string Name() const override { return "core"; }
  int AlgorithmVersion() const override { return 7; }  // 2: adaptive SIFT, guided matching, retries; 3: principal-point prior; 4: model-guided matching; 5: dense pass from the sparse model as written to disk; 6: a chunked run's timings in timing.json, not report.json; 7: bundle adjustment with hand-written derivatives and a held scale gauge, the model-guided pass continuing the first model
  std::vector<OptionSection> Options() override {
    return {MakeSection("Core", "core", o_),
            MakeSection("Features", "core", o_.classical.features),
            MakeSection("Matching", "core", o_.classical.matching),
            MakeSection("Mapper", "core", o_.classical.mapper),
            MakeSection("PatchMatch", "core", o_.classical.mvs),
            MakeSection("Classical", "core", o_.classical),
            MakeSection("Dage", "core", o_.dage),
            MakeSection("Chunks", "core", o_.chunks)};
  }
  void Check() const override {
    if (o_.type == "dage" && (o_.dage.weights.empty() || o_.dage.config.empty()))
      Fail("--core dage", "needs --weights W.safetensors and --config C.json", "give both, or use --core classical");
    if (!o_.intrinsics.empty()) ParseKnownIntrinsics(o_.intrinsics);  // a bad value fails before any work
    if (!o_.poses.empty() && o_.type != "classical") Fail("--poses", "is supported by the classical core only", "use --core classical");
    if (!o_.poses.empty() && o_.chunks.size > 0) Fail("--chunk", "cannot be combined with --poses (known poses need no chunks)", "leave --chunk out");
    if (o_.chunks.size < 0) Fail("--chunk", "must be 0 (automatic) or a frame count", "pass --chunk N");
    if (o_.images_per_matching_unit < 1) Fail("--Core.images_per_matching_unit", "must be at least 1", "pass a positive image count");
  }
  void Run(const StageContext& ctx) override {
    // A chunked run loads each chunk's images when it solves it, not the whole sequence.
    auto frames = LoadFrames(ctx.StageDir("ingest"), /*with_images=*/false);
    const int chunk_size = ChunkSizeFor(int(frames.size()));
    nlohmann::json rep;
    if (chunk_size > 0) {
      ChunkOptions co = o_.chunks;
      co.size = chunk_size;
      nlohmann::json graph = RunChunked(frames, co, ChunkSolverOf(ctx), ChunkSetup(ctx));
      WriteJsonFile(ctx.out_dir + "/" + kStageTimingFile, graph["timing"]);
      graph.erase("timing");
      rep = {{"core", o_.type}, {"chunked", true}, {"registered", graph["registered"]}, {"unregistered", int(frames.size()) - graph["registered"].get<int>()},
             {"chunk_graph", graph}};
      WriteJsonFile(ctx.out_dir + "/report.json", rep);
      return;
    }
    for (auto& f : frames) f.image = LoadFrameImage(f);
    Prediction pred;
    if (o_.type == "classical") {
      // One pass, through the units of Phases(): each is read back when an earlier run (or a
      // worker process) finished it, and computed here otherwise.
      const ClassicalSetup cs = SetupClassical(frames);
      ClassicalReport cr;
      pred = ClassicalSparseUnit(frames, cs.options, cs.Known(), cs.Poses(), ctx.work_dir, MatchingUnits(int(frames.size())), &cr);
      RunClassicalDense(frames, cs.options, pred, &cr, ClassicalMvsUnitDir(ctx.work_dir));
      rep = ClassicalReportJson(cr, cs);
      WriteJsonFile(ctx.out_dir + "/" + kStageTimingFile, ClassicalTimingJson(cr));
    } else {
      pred = SolveDage(frames, &rep);
    }
    WritePrediction(ctx.out_dir, pred);
    WriteJsonFile(ctx.out_dir + "/report.json", rep);
  }

  // The one-pass classical core splits into features per frame, the choice of candidate pairs,
  // matching per block of pairs,
  // the mapping, then PatchMatch per frame (photometric, then geometric); a chunked run or the
  // network is one unit.
  std::vector<WorkPhase> Phases(const StageContext& ctx) override {
    const int n = int(LoadFrames(ctx.StageDir("ingest"), /*with_images=*/false).size());
    if (const int chunk_size = ChunkSizeFor(n); chunk_size > 0) {
      // Chunks, then the stitching (loops and the pose graph) in the stage's Run.
      ChunkOptions co = o_.chunks;
      co.size = chunk_size;
      return {{"chunks", ChunkCount(co, n)}};
    }
    if (o_.type != "classical") return {};
    std::vector<WorkPhase> phases{{"features", n}, {"pairs", 1}, {"matching", MatchingUnits(n)}, {"mapping", 1}};
    if (o_.classical.dense) {
      phases.push_back({"photometric", n});
      if (o_.classical.mvs.geom_iterations > 0) phases.push_back({"geometric", n});
    }
    return phases;
  }

  void RunUnit(const StageContext& ctx, const std::string& phase, int unit) override {
    auto frames = LoadFrames(ctx.StageDir("ingest"), /*with_images=*/false);
    if (phase == "chunks") {
      ChunkOptions co = o_.chunks;
      co.size = ChunkSizeFor(int(frames.size()));
      if (co.size <= 0) Stage::RunUnit(ctx, phase, unit);
      SolveChunk(frames, co, ChunkSolverOf(ctx), ChunkSetup(ctx), unit);
      return;
    }
    const ClassicalSetup cs = SetupClassical(frames);
    if (phase == "features") {
      // One image's pixels only.
      frames.at(unit).image = LoadFrameImage(frames.at(unit));
      ClassicalFeaturesUnit(frames[unit], cs.options, ctx.work_dir, unit);
      return;
    }
    if (phase == "pairs") {
      // Every frame's features (retrieval compares them all); no pixels.
      ClassicalPairsUnit(frames, cs.options, cs.Known(), ctx.work_dir);
      return;
    }
    if (phase == "matching") {
      // Its block's features and the frames' sizes and cameras; no pixels.
      ClassicalMatchingUnit(frames, cs.options, cs.Known(), ctx.work_dir, unit, MatchingUnits(int(frames.size())));
      return;
    }
    if (phase == "mapping") {
      // The features units' files; pixels only for a frame whose features unit is missing.
      ClassicalSparseUnit(frames, cs.options, cs.Known(), cs.Poses(), ctx.work_dir, MatchingUnits(int(frames.size())), nullptr);
      return;
    }
    if (phase != "photometric" && phase != "geometric") Stage::RunUnit(ctx, phase, unit);
    Prediction pred = ReadClassicalSparseUnit(ctx.work_dir, nullptr);
    const PatchMatchUnit only{phase == "geometric", unit};
    // The pixels of the frame, its sources and (geometric) their sources only.
    const std::vector<char> needed = PatchMatchFramesNeeded(pred, cs.options.mvs, &only, !cs.options.mvs.depth_prior.empty());
    for (size_t i = 0; i < frames.size(); ++i)
      if (i < needed.size() && needed[i]) frames[i].image = LoadFrameImage(frames[i]);
    RunClassicalDense(frames, cs.options, pred, nullptr, ClassicalMvsUnitDir(ctx.work_dir), &only);
  }

 private:
  ChunkSolver ChunkSolverOf(const StageContext& ctx) const {
    return [this, work = ctx.work_dir](const std::vector<Frame>& f, const std::vector<int>& index, ChunkUnitKind kind, nlohmann::json* r) {
      if (o_.type != "classical") return SolveDage(f, r);
      // Each frame's features once for all the chunks and loop chunks that hold it.
      const ClassicalSetup cs = SetupClassical(f, kind);
      ClassicalReport cr;
      Prediction pred = ClassicalWithSharedFeatures(f, index, cs.options, cs.Known(), work, &cr);
      *r = ClassicalReportJson(cr, cs);
      return pred;
    };
  }
  // The classical core's chunks are solved several at once, one thread each: most of a chunk's
  // time is the incremental mapping, which runs on one thread. A DAGE chunk is sized to the
  // memory budget, so one at a time.
  ChunkedRunSetup ChunkSetup(const StageContext& ctx) const {
    ChunkedRunSetup setup{ctx.work_dir, ctx.out_dir, o_.type == "dage"};
    if (o_.type == "classical") {
      setup.workers = WorkerThreads() > 0 ? WorkerThreads() : UsableCpuCount();
      setup.threads_each = 1;
    }
    return setup;
  }
  int MatchingUnits(int frames) const { return std::max(1, (frames + o_.images_per_matching_unit - 1) / o_.images_per_matching_unit); }

  // Frames per chunk, or 0 for one pass: as given, else automatic (the DAGE core when one pass
  // would exceed the memory budget).
  int ChunkSizeFor(int n) const {
    if (o_.chunks.size > 0) return n > o_.chunks.size ? o_.chunks.size : 0;
    if (o_.type != "dage") return 0;
    const int fit = DageFramesWithinMemory(o_.dage, o_.chunks.max_memory_gib);
    return n > fit ? std::max(2, fit) : 0;
  }

  // What the classical core is given besides the frames: fixed intrinsics or poses, and its
  // options for what the frames are (kind: a unit of a chunked run).
  struct ClassicalSetup {
    std::optional<KnownIntrinsics> known;
    std::vector<Pose> poses;
    ClassicalOptions options;
    const KnownIntrinsics* Known() const { return known ? &*known : nullptr; }
    const std::vector<Pose>* Poses() const { return poses.empty() ? nullptr : &poses; }
  };
  ClassicalSetup SetupClassical(const std::vector<Frame>& frames, std::optional<ChunkUnitKind> kind = std::nullopt) const {
    ClassicalSetup cs;
    if (!o_.intrinsics.empty()) cs.known = ParseKnownIntrinsics(o_.intrinsics);
    if (!o_.poses.empty()) {
      // One read of the model for its poses and, unless given, its intrinsics.
      SelectOptions sel;
      sel.with_depth = false;
      const GroundTruth model = LoadGroundTruth(o_.poses, sel);
      cs.poses = KnownPosesOf(frames, model, o_.poses);
      if (!cs.known) cs.known = KnownIntrinsicsOf(model, o_.poses);
    }
    cs.options = o_.classical;
    ClassicalOptions& co = cs.options;
    if (kind == ChunkUnitKind::kChunk && co.matching.mode == "auto") {
      // A chunk is a stretch of an ordered sequence: its neighbours in the sequence are the
      // pairs that overlap, and loops are the chunked run's own business.
      co.matching.mode = "sequential";
      co.matching.loop_candidates = 0;
    } else if (kind == ChunkUnitKind::kLoop) {
      // A loop chunk only has to place its two ends together: no second, model-guided pass.
      co.matching.model_guided = false;
    }
    return cs;
  }
  static nlohmann::json ClassicalReportJson(const ClassicalReport& cr, const ClassicalSetup& cs) {
    return {{"core", "classical"}, {"registered", cr.registered}, {"unregistered", cr.unregistered}, {"focal_initial", cr.focal_initial},
            {"focal_final", cr.focal_final}, {"lens_k1_k2_p1_p2", cr.lens}, {"reprojection_rmse_px", cr.reprojection_rmse_px}, {"points", cr.points},
            {"mean_track_length", cr.mean_track_length}, {"features_per_image", cr.features_per_image}, {"intrinsics_given", cs.known.has_value()},
            {"poses_given", !cs.poses.empty()}, {"model_guided_pairs", cr.model_guided_pairs},
            {"features", cr.covariant_features ? "covariant DSP-SIFT" : "SIFT"}};
  }
  // How the run went rather than what it computed (see kStageTimingFile).
  static nlohmann::json ClassicalTimingJson(const ClassicalReport& cr) {
    return {{"seconds_sparse", cr.seconds_sparse}, {"seconds_dense", cr.seconds_dense}, {"sparse_units_reused", cr.sparse_units_reused},
            {"dense_units_reused", cr.dense_units_reused}};
  }

  // The network on a chunk or on the whole set.
  Prediction SolveDage(const std::vector<Frame>& frames, nlohmann::json* report) const {
    std::optional<Intrinsics> known;
    // (The network takes one focal for the whole set: a rig file is refused here.)
    if (!o_.intrinsics.empty()) known = ParseIntrinsicsSpec(o_.intrinsics);
    return RunDageCore(frames, o_.dage, known ? &*known : nullptr, report);
  }

  CoreOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeCoreStage(CoreOptions& options) { return std::make_unique<CoreStage>(options); }

}  // namespace dage
