#include "stages/eval/eval_stage.h"

#include <filesystem>

#include "datasets/loaders.h"
#include "export/frames_io.h"
#include "export/ply_io.h"
#include "export/prediction_io.h"
#include "stages/eval/eval.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

class EvalStage : public Stage {
 public:
  explicit EvalStage(EvalOptions& o) : o_(o) {}
  std::string Name() const override { return "eval"; }
  int AlgorithmVersion() const override { return 1; }
  std::vector<OptionSection> Options() override { return {MakeSection("Eval", "eval", o_)}; }
  bool Enabled() const override { return !o_.gt.empty(); }
  void Run(const StageContext& ctx) override {
    const auto frames = LoadFrames(ctx.StageDir("ingest"));
    const Prediction pred = ReadPrediction(ctx.prediction_dir);
    const GroundTruth gt = LoadGroundTruth(o_.gt);
    PointCloud cloud;
    const std::string cloud_path = ctx.StageDir("fuse") + "/cloud.ply";
    const bool have_cloud = fs::exists(cloud_path);
    if (have_cloud) cloud = ReadPlyCloud(cloud_path);
    std::vector<cv::Mat> images;
    for (const auto& f : frames) images.push_back(f.image);
    EvaluateAll(images, pred, have_cloud ? &cloud : nullptr, gt, o_, ctx.out_dir);
  }

 private:
  EvalOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeEvalStage(EvalOptions& options) { return std::make_unique<EvalStage>(options); }

}  // namespace dage
