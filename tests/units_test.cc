// A stage run unit by unit through `dage run-unit`, as cluster tasks run it, with no scheduler:
// a plan completed after the stages before it decides as the driver does (the same key, up to
// date or not), and its units and finish commit the stage with a local run's outputs.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "pipeline/pipeline.h"
#include "pipeline/stage_plan.h"
#include "pipeline/stage_registry.h"
#include "pipeline/units.h"
#include "scene/json_utils.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {

std::string Args(const std::string& ws) { return "reconstruct " + test::CachedSceneDir(320, 240, 6) + "/images --sparse-only --mesh none -o " + ws; }

nlohmann::json Stages(const std::string& ws) { return ReadJsonFile(ws + "/manifest.json")["stages"]; }

// A pending plan of `stage` with the workspace's recorded options, changed by edit.
void WritePendingPlan(const std::string& ws, const std::string& stage, const std::function<void(PipelineOptions&)>& edit) {
  PipelineOptions opt;
  LoadRecordedOptions(ws, opt);
  edit(opt);
  UnitPlan plan;
  plan.stage = stage;
  plan.workspace = ws;
  plan.token = "test";
  plan.options = nlohmann::json::object();
  for (const auto& sec : AllOptionSections(opt)) plan.options[sec.name] = sec.ToJson();
  WriteUnitPlan(plan);
}

int RunUnit(const std::string& ws, const std::string& stage, const std::string& unit, std::string* out) {
  return test::RunDage("-v run-unit " + ws + " " + stage + " " + unit, out);
}

}  // namespace

TEST(Units, APlanMadeAfterTheEarlierStagesDecidesAsTheDriverAndItsUnitsCommitTheStage) {
  test::TempDir t("units");
  const std::string ws = t / "ws";
  std::string out;
  ASSERT_EQ(test::RunDage(Args(ws), &out), 0) << out;
  const nlohmann::json before = Stages(ws);

  // The same options: the plan finds the stage up to date under the key the driver recorded,
  // and its units have nothing to do.
  WritePendingPlan(ws, "fuse", [](PipelineOptions&) {});
  ASSERT_EQ(RunUnit(ws, "fuse", "plan", &out), 0) << out;
  UnitPlan plan = ReadUnitPlan(ws, "fuse");
  EXPECT_TRUE(plan.planned);
  EXPECT_TRUE(plan.up_to_date);
  EXPECT_EQ(plan.key, before["fuse"]["key"]);
  EXPECT_EQ(plan.params, before["fuse"]["params"]);
  EXPECT_EQ(plan.prediction_dir, ws + "/core");
  ASSERT_EQ(RunUnit(ws, "fuse", "finish", &out), 0) << out;
  EXPECT_EQ(Stages(ws)["fuse"]["finished"], before["fuse"]["finished"]);

  // A changed option of the stage: a new key; three units of frames, then the finish, which is
  // killed after moving the outputs into place and before recording them, then run again.
  const auto edit = [](PipelineOptions& o) {
    o.fuse.voxel_size_rel = 0.004;
    o.fuse.frames_per_unit = 2;
  };
  WritePendingPlan(ws, "fuse", edit);
  ASSERT_EQ(RunUnit(ws, "fuse", "plan", &out), 0) << out;
  plan = ReadUnitPlan(ws, "fuse");
  EXPECT_FALSE(plan.up_to_date);
  EXPECT_NE(plan.key, before["fuse"]["key"]);
  // Units of a stage not planned for them are refused by name.
  EXPECT_NE(RunUnit(ws, "fuse", "frames:3", &out), 0);
  EXPECT_NE(out.find("past the last unit of phase frames (3 units)"), std::string::npos) << out;
  EXPECT_NE(RunUnit(ws, "fuse", "frames:2-1", &out), 0);
  EXPECT_NE(out.find("FIRST <= LAST"), std::string::npos) << out;
  // One unit alone, then a range as one cluster task runs it: the unit already done is skipped
  // and the range stops at the phase's last unit.
  ASSERT_EQ(RunUnit(ws, "fuse", "frames:1", &out), 0) << out;
  ASSERT_EQ(RunUnit(ws, "fuse", "frames:0-3", &out), 0) << out;
  EXPECT_NE(out.find("unit frames:1 of stage fuse is already done"), std::string::npos) << out;
  ASSERT_EQ(setenv("DAGE_FAULT", "fuse:commit", 1), 0);
  EXPECT_NE(RunUnit(ws, "fuse", "finish", &out), 0) << out;
  unsetenv("DAGE_FAULT");
  EXPECT_EQ(Stages(ws)["fuse"]["key"], before["fuse"]["key"]) << "the kill came before the commit recorded the stage";
  ASSERT_EQ(RunUnit(ws, "fuse", "finish", &out), 0) << out;
  EXPECT_NE(out.find("already done"), std::string::npos) << out;
  const nlohmann::json after = Stages(ws);
  EXPECT_EQ(after["fuse"]["status"], "done");
  EXPECT_EQ(after["fuse"]["key"], plan.key);
  ASSERT_EQ(after["fuse"]["units"]["frames"].size(), 3u);
  EXPECT_EQ(after["fuse"]["units"]["frames"][0]["task_first"], 0);
  EXPECT_FALSE(after["fuse"]["units"]["frames"][1].contains("task_first"));
  EXPECT_EQ(after["fuse"]["units"]["frames"][2]["task_first"], 0);
  EXPECT_FALSE(fs::exists(plan.work_dir)) << "the committed stage's scratch is removed";
  EXPECT_FALSE(fs::exists(ws + "/fuse.partial"));

  // The driver agrees: with those options it finds fuse up to date, and the outputs are a
  // local run's with them.
  ASSERT_EQ(test::RunDage(Args(ws) + " --Fuse.voxel_size_rel 0.004 --Fuse.frames_per_unit 2", &out), 0) << out;
  EXPECT_NE(out.find("fuse    up-to-date"), std::string::npos) << out;
  test::TempDir l("units-local");
  ASSERT_EQ(test::RunDage(Args(l / "ws") + " --Fuse.voxel_size_rel 0.004", &out), 0) << out;
  EXPECT_EQ(Stages(l / "ws")["fuse"]["outputs"], after["fuse"]["outputs"]);
}
