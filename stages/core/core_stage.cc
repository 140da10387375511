#include "stages/core/core_stage.h"

#include "base/error.h"
#include "base/json_file.h"
#include "datasets/intrinsics_spec.h"
#include "export/frames_io.h"
#include "export/prediction_io.h"
#include "stages/core/classical/classical_core.h"
#include "stages/core/dage_core.h"

namespace dage {
namespace {

class CoreStage : public Stage {
 public:
  explicit CoreStage(CoreOptions& o) : o_(o) {}
  std::string Name() const override { return "core"; }
  int AlgorithmVersion() const override { return 3; }  // 2: adaptive SIFT, guided matching, retries; 3: principal-point prior
  std::vector<OptionSection> Options() override {
    return {MakeSection("Core", "core", o_),
            MakeSection("Features", "core", o_.classical.features),
            MakeSection("Matching", "core", o_.classical.matching),
            MakeSection("Mapper", "core", o_.classical.mapper),
            MakeSection("PatchMatch", "core", o_.classical.mvs),
            MakeSection("Classical", "core", o_.classical),
            MakeSection("Dage", "core", o_.dage)};
  }
  void Check() const override {
    if (o_.type == "dage" && (o_.dage.weights.empty() || o_.dage.config.empty()))
      Fail("--core dage", "needs --weights W.safetensors and --config C.json", "give both, or use --core classical");
    if (!o_.intrinsics.empty()) ParseKnownIntrinsics(o_.intrinsics);  // a bad value fails before any work
  }
  void Run(const StageContext& ctx) override {
    const auto frames = LoadFrames(ctx.StageDir("ingest"));
    Prediction pred;
    nlohmann::json rep;
    if (o_.type == "classical") {
      std::optional<KnownIntrinsics> known;
      if (!o_.intrinsics.empty()) known = ParseKnownIntrinsics(o_.intrinsics);
      ClassicalReport cr;
      pred = RunClassicalCore(frames, o_.classical, known ? &*known : nullptr, &cr);
      rep = {{"core", "classical"}, {"registered", cr.registered}, {"unregistered", cr.unregistered}, {"focal_initial", cr.focal_initial},
             {"focal_final", cr.focal_final}, {"reprojection_rmse_px", cr.reprojection_rmse_px}, {"points", cr.points},
             {"mean_track_length", cr.mean_track_length}, {"seconds_sparse", cr.seconds_sparse}, {"seconds_dense", cr.seconds_dense},
             {"features_per_image", cr.features_per_image}, {"intrinsics_given", known.has_value()}};
    } else {
      std::optional<Intrinsics> known;
      // (The network takes one focal for the whole set: a rig file is refused here.)
      if (!o_.intrinsics.empty()) known = ParseIntrinsicsSpec(o_.intrinsics);
      pred = RunDageCore(frames, o_.dage, known ? &*known : nullptr, &rep);
    }
    WritePrediction(ctx.out_dir, pred);
    WriteJsonFile(ctx.out_dir + "/report.json", rep);
  }

 private:
  CoreOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeCoreStage(CoreOptions& options) { return std::make_unique<CoreStage>(options); }

}  // namespace dage
