#include "stages/ingest/ingest_stage.h"

#include <spdlog/spdlog.h>

#include "base/error.h"
#include "base/json_file.h"
#include "stages/ingest/ingest.h"

namespace dage {
namespace {

class IngestStage : public Stage {
 public:
  explicit IngestStage(IngestOptions& o) : o_(o) {}
  std::string Name() const override { return "ingest"; }
  int AlgorithmVersion() const override { return 1; }
  std::vector<OptionSection> Options() override { return {MakeSection("Ingest", "ingest", o_)}; }
  // The frames it writes are what later stages split their units by.
  bool ShapesLaterUnits() const override { return true; }
  void Run(const StageContext& ctx) override {
    if (o_.input.empty()) Fail(ctx.workspace, "has no ingested frames", "run dage reconstruct INPUT -o WS first");
    const IngestReport rep = RunIngest(o_.input, ctx.out_dir, o_);
    for (const auto& p : rep.problems) spdlog::warn("ingest: skipped {}", p);
    if (!rep.ignored.empty()) {
      std::string names;
      for (size_t i = 0; i < rep.ignored.size() && i < 5; ++i) names += (i ? ", " : "") + rep.ignored[i];
      if (rep.ignored.size() > 5) names += ", ...";
      spdlog::warn("ingest: ignored {} file(s) that are not images: {}", rep.ignored.size(), names);
    }
    WriteJsonFile(ctx.out_dir + "/report.json", {{"frames", rep.frames}, {"problems", rep.problems}, {"ignored", rep.ignored}});
  }

 private:
  IngestOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeIngestStage(IngestOptions& options) { return std::make_unique<IngestStage>(options); }

}  // namespace dage
