#include "stages/eval/eval_stage.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>

#include "datasets/loaders.h"
#include "export/frames_io.h"
#include "export/ply_io.h"
#include "export/prediction_io.h"
#include "scene/json_utils.h"
#include "stages/eval/eval.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

class EvalStage : public Stage {
 public:
  explicit EvalStage(EvalOptions& o) : o_(o) {}
  std::string Name() const override { return "eval"; }
  int AlgorithmVersion() const override { return 3; }  // 3: the chunk graph in the report
  std::vector<OptionSection> Options() override { return {MakeSection("Eval", "eval", o_)}; }
  bool Enabled() const override { return !o_.gt.empty() || !o_.gt_scan.empty(); }
  void Run(const StageContext& ctx) override {
    const auto t0 = std::chrono::steady_clock::now();
    const auto frames = LoadFrames(ctx.StageDir("ingest"));
    const Prediction pred = ReadPrediction(ctx.prediction_dir);
    const auto t1 = std::chrono::steady_clock::now();
    const GroundTruth gt = o_.gt.empty() ? GroundTruth{} : LoadGroundTruth(o_.gt);
    const auto t2 = std::chrono::steady_clock::now();
    PointCloud cloud;
    const std::string cloud_path = ctx.StageDir("fuse") + "/cloud.ply";
    const bool have_cloud = fs::exists(cloud_path);
    if (have_cloud) cloud = ReadPlyCloud(cloud_path);
    std::vector<cv::Mat> images;
    for (const auto& f : frames) images.push_back(f.image);
    // A chunked core's graph, for the report's chunk view.
    nlohmann::json chunk_graph;
    const std::string core_report = ctx.StageDir("core") + "/report.json";
    if (fs::exists(core_report)) {
      const nlohmann::json cr = ReadJsonFile(core_report);
      if (cr.contains("chunk_graph")) chunk_graph = cr["chunk_graph"];
    }
    EvaluateAll(images, pred, have_cloud ? &cloud : nullptr, gt, o_, ctx.out_dir, chunk_graph.is_object() ? &chunk_graph : nullptr);
    const auto secs = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };
    spdlog::debug("eval: workspace read {:.1f} s, ground truth read {:.1f} s, metrics and report {:.1f} s", secs(t0, t1), secs(t1, t2),
                  secs(t2, std::chrono::steady_clock::now()));
  }

 private:
  EvalOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeEvalStage(EvalOptions& options) { return std::make_unique<EvalStage>(options); }

}  // namespace dage
