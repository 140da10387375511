#include "stages/core/core_stage.h"

#include "base/error.h"
#include "base/json_file.h"
#include "datasets/intrinsics_spec.h"
#include "datasets/loaders.h"
#include "export/frames_io.h"
#include "export/prediction_io.h"
#include "stages/core/chunks/chunked_run.h"
#include "stages/core/classical/classical_core.h"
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
  int AlgorithmVersion() const override { return 4; }  // 2: adaptive SIFT, guided matching, retries; 3: principal-point prior; 4: model-guided matching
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
  }
  void Run(const StageContext& ctx) override {
    // A chunked run loads each chunk's images when it solves it, not the whole sequence.
    auto frames = LoadFrames(ctx.StageDir("ingest"), /*with_images=*/false);
    const int chunk_size = ChunkSizeFor(int(frames.size()));
    nlohmann::json rep;
    if (chunk_size > 0) {
      ChunkOptions co = o_.chunks;
      co.size = chunk_size;
      ChunkedRunSetup setup{ctx.work_dir, ctx.out_dir, o_.type == "dage"};
      nlohmann::json graph = RunChunked(
          frames, co, [this](const std::vector<Frame>& f, ChunkUnitKind kind, nlohmann::json* r) { return Solve(f, r, "", kind); }, setup);
      rep = {{"core", o_.type}, {"chunked", true}, {"registered", graph["registered"]}, {"unregistered", int(frames.size()) - graph["registered"].get<int>()},
             {"chunk_graph", graph}};
      WriteJsonFile(ctx.out_dir + "/report.json", rep);
      return;
    }
    for (auto& f : frames) f.image = LoadFrameImage(f);
    // One pass keeps its dense per-frame maps in the stage's scratch as they finish.
    const Prediction pred = Solve(frames, &rep, ctx.work_dir + "/mvs");
    WritePrediction(ctx.out_dir, pred);
    WriteJsonFile(ctx.out_dir + "/report.json", rep);
  }

 private:
  // Frames per chunk, or 0 for one pass: as given, else automatic (the DAGE core when one pass
  // would exceed the memory budget).
  int ChunkSizeFor(int n) const {
    if (o_.chunks.size > 0) return n > o_.chunks.size ? o_.chunks.size : 0;
    if (o_.type != "dage") return 0;
    const int fit = DageFramesWithinMemory(o_.dage, o_.chunks.max_memory_gib);
    return n > fit ? std::max(2, fit) : 0;
  }

  // kind: what the frames are when they are one unit of a chunked run.
  Prediction Solve(const std::vector<Frame>& frames, nlohmann::json* report, const std::string& unit_dir = "",
                   std::optional<ChunkUnitKind> kind = std::nullopt) const {
    Prediction pred;
    nlohmann::json& rep = *report;
    if (o_.type == "classical") {
      std::optional<KnownIntrinsics> known;
      std::vector<Pose> poses;
      if (!o_.intrinsics.empty()) known = ParseKnownIntrinsics(o_.intrinsics);
      if (!o_.poses.empty()) {
        // One read of the model for its poses and, unless given, its intrinsics.
        SelectOptions sel;
        sel.with_depth = false;
        const GroundTruth model = LoadGroundTruth(o_.poses, sel);
        poses = KnownPosesOf(frames, model, o_.poses);
        if (!known) known = KnownIntrinsicsOf(model, o_.poses);
      }
      ClassicalReport cr;
      ClassicalOptions co = o_.classical;
      if (kind == ChunkUnitKind::kChunk && co.matching.mode == "auto") {
        // A chunk is a stretch of an ordered sequence: its neighbours in the sequence are the
        // pairs that overlap, and loops are the chunked run's own business.
        co.matching.mode = "sequential";
        co.matching.loop_candidates = 0;
      } else if (kind == ChunkUnitKind::kLoop) {
        // A loop chunk only has to place its two ends together: no second, model-guided pass.
        co.matching.model_guided = false;
      }
      pred = RunClassicalCore(frames, co, known ? &*known : nullptr, &cr, poses.empty() ? nullptr : &poses, unit_dir);
      rep = {{"core", "classical"}, {"registered", cr.registered}, {"unregistered", cr.unregistered}, {"focal_initial", cr.focal_initial},
             {"focal_final", cr.focal_final}, {"lens_k1_k2_p1_p2", cr.lens}, {"reprojection_rmse_px", cr.reprojection_rmse_px}, {"points", cr.points},
             {"mean_track_length", cr.mean_track_length}, {"seconds_sparse", cr.seconds_sparse}, {"seconds_dense", cr.seconds_dense},
             {"features_per_image", cr.features_per_image}, {"intrinsics_given", known.has_value()}, {"poses_given", !poses.empty()}, {"model_guided_pairs", cr.model_guided_pairs},
             {"dense_units_reused", cr.dense_units_reused}};
    } else {
      std::optional<Intrinsics> known;
      // (The network takes one focal for the whole set: a rig file is refused here.)
      if (!o_.intrinsics.empty()) known = ParseIntrinsicsSpec(o_.intrinsics);
      pred = RunDageCore(frames, o_.dage, known ? &*known : nullptr, &rep);
    }
    return pred;
  }

  CoreOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeCoreStage(CoreOptions& options) { return std::make_unique<CoreStage>(options); }

}  // namespace dage
