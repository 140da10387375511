#include "stages/fuse/fuse_stage.h"

#include <algorithm>

#include "base/error.h"
#include "base/json_file.h"
#include "export/frames_io.h"
#include "export/ply_io.h"
#include "export/prediction_io.h"
#include "stages/fuse/fuse.h"

namespace dage {
namespace {

class FuseStage : public Stage {
 public:
  explicit FuseStage(FuseOptions& o) : o_(o) {}
  std::string Name() const override { return "fuse"; }
  int AlgorithmVersion() const override { return 1; }
  void Check() const override {
    if (o_.frames_per_unit < 1) Fail("--Fuse.frames_per_unit", "must be at least 1", "pass a positive frame count");
  }
  std::vector<OptionSection> Options() override { return {MakeSection("Fuse", "fuse", o_)}; }
  void Run(const StageContext& ctx) override {
    const auto frames = LoadFrames(ctx.StageDir("ingest"));
    Prediction pred = ReadPrediction(ctx.prediction_dir);
    FuseReport fr;
    const PointCloud cloud = FusePrediction(frames, pred, o_, &fr, ctx.work_dir);
    if (cloud.size() == 0) Fail(ctx.prediction_dir, "fusion kept no points", "lower --conf or check the core's output");
    WritePly(ctx.out_dir + "/cloud.ply", cloud);
    // ICP moved frames: their corrected poses are this stage's prediction, which every later
    // stage reads (the pointmaps themselves are unchanged and stay where they are).
    if (o_.icp) WritePrediction(ctx.out_dir, pred, /*reference_maps=*/true);
    WriteJsonFile(ctx.out_dir + "/report.json", {{"input_points", fr.input_points}, {"after_confidence", fr.after_confidence},
                                                 {"after_consistency", fr.after_consistency}, {"after_voxel", fr.after_voxel},
                                                 {"after_outliers", fr.after_outliers}, {"icp_rejected", fr.icp_rejected},
                                                 {"icp_moved", fr.icp_moved}, {"extent", fr.extent}});
  }

  // Each frame's share of the cloud (masks, multi-view consistency, world coordinates) in
  // groups of frames; then Run: ICP, the voxel grid, outliers and normals over all of them.
  std::vector<WorkPhase> Phases(const StageContext& ctx) override {
    const int n = int(LoadFrames(ctx.StageDir("ingest"), /*with_images=*/false).size());
    return {{"frames", (n + o_.frames_per_unit - 1) / o_.frames_per_unit}};
  }
  void RunUnit(const StageContext& ctx, const std::string& phase, int unit) override {
    if (phase != "frames") Stage::RunUnit(ctx, phase, unit);
    auto frames = LoadFrames(ctx.StageDir("ingest"), /*with_images=*/false);
    std::vector<int> group;
    for (int i = unit * o_.frames_per_unit; i < std::min(int(frames.size()), (unit + 1) * o_.frames_per_unit); ++i) {
      group.push_back(i);
      frames[i].image = LoadFrameImage(frames[i]);  // its colours
    }
    Prediction pred = ReadPrediction(ctx.prediction_dir);
    FusePrediction(frames, pred, o_, nullptr, ctx.work_dir, &group);
  }

 private:
  FuseOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeFuseStage(FuseOptions& options) { return std::make_unique<FuseStage>(options); }

}  // namespace dage
