#include "stages/refine/refine_stage.h"

#include "base/json_file.h"
#include "export/frames_io.h"
#include "export/prediction_io.h"
#include "stages/refine/refine.h"

namespace dage {
namespace {

class RefineStage : public Stage {
 public:
  explicit RefineStage(RefineOptions& o) : o_(o) {}
  std::string Name() const override { return "refine"; }
  int AlgorithmVersion() const override { return 2; }  // 2: bundle adjustment with hand-written derivatives and a held scale gauge
  std::vector<OptionSection> Options() override { return {MakeSection("Refine", "refine", o_)}; }
  bool Enabled() const override { return o_.enabled; }
  void Run(const StageContext& ctx) override {
    const auto frames = LoadFrames(ctx.StageDir("ingest"));
    Prediction pred = ReadPrediction(ctx.prediction_dir);
    const RefineReport rr = RefinePrediction(frames, pred, o_);
    WritePrediction(ctx.out_dir, pred);
    WriteJsonFile(ctx.out_dir + "/report.json", {{"rmse_before_px", rr.rmse_before_px}, {"rmse_after_px", rr.rmse_after_px}, {"tracks", rr.tracks},
                                                 {"observations", rr.observations}, {"pairs", rr.pairs},
                                                 {"per_frame_error_px", rr.per_frame_error_px}, {"rejected", rr.rejected}});
  }

 private:
  RefineOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeRefineStage(RefineOptions& options) { return std::make_unique<RefineStage>(options); }

}  // namespace dage
