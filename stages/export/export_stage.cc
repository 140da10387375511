#include <filesystem>

#include "export/frames_io.h"
#include "export/prediction_io.h"
#include "stages/export/export_stage.h"
#include "stages/export/run_export.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

class ExportStage : public Stage {
 public:
  explicit ExportStage(ExportOptions& o) : o_(o) {}
  std::string Name() const override { return "export"; }
  int AlgorithmVersion() const override { return 1; }
  std::vector<OptionSection> Options() override { return {MakeSection("Export", "export", o_)}; }
  void Run(const StageContext& ctx) override {
    const std::string frames_dir = ctx.StageDir("ingest");
    const auto frames = LoadFrames(frames_dir);
    const Prediction pred = ReadPrediction(ctx.prediction_dir);
    const std::string cloud = ctx.StageDir("fuse") + "/cloud.ply", mesh = ctx.StageDir("mesh") + "/mesh.ply";
    RunExport(frames, pred, fs::exists(cloud) ? cloud : "", fs::exists(mesh) ? mesh : "", ctx.out_dir, o_);
  }

 private:
  ExportOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeExportStage(ExportOptions& options) { return std::make_unique<ExportStage>(options); }

}  // namespace dage
