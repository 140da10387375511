// The makespan projection: list scheduling, phases as barriers, scaling to more images.
#include <gtest/gtest.h>

#include <filesystem>

#include "base/json_file.h"
#include "pipeline/makespan.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

TEST(Makespan, LongestFirstOntoTheLeastLoadedSlot) {
  // 3,3 on two slots, then 2,2,2: 5, 5, then 7 (the optimum, 3+3 | 2+2+2, is 6; LPT is within 4/3).
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({2, 3, 2, 3, 2}, 2), 7.0);
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({2, 3, 2, 3, 2}, 1), 12.0);
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({2, 3, 2, 3, 2}, 5), 3.0);
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({2, 3, 2, 3, 2}, 64), 3.0);
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({}, 4), 0.0);
}

TEST(Makespan, PhasesAreBarriersAndOneUnitPhasesScaleWithTheImages) {
  test::TempDir t("makespan");
  fs::create_directories(t / "ws/ingest");
  nlohmann::json frames = {{"frames", nlohmann::json::array()}};
  for (int i = 0; i < 4; ++i) frames["frames"].push_back({{"name", std::to_string(i)}});
  WriteJsonFile(t / "ws/ingest/frames.json", frames);
  // ingest: one 2 s unit; core: mapping 10 s, then 4 photometric units of 1 s, then finish 1 s.
  nlohmann::json per_frame = nlohmann::json::array();
  for (int i = 0; i < 4; ++i) per_frame.push_back({{"unit", i}, {"seconds", 1.0}, {"start", 20.0 + i}});
  const nlohmann::json m = {{"stages",
                             {{"ingest", {{"status", "done"}, {"seconds", 2.0}}},
                              {"core",
                               {{"status", "done"},
                                {"seconds", 99.0},
                                {"units",
                                 {{"mapping", {{{"unit", 0}, {"seconds", 10.0}, {"start", 10.0}}}},
                                  {"photometric", per_frame},
                                  {"finish", {{{"unit", 0}, {"seconds", 1.0}, {"start", 30.0}}}}}}}}}}};
  WriteJsonFile(t / "ws/manifest.json", m);
  MakespanOptions o;
  o.nodes = {1, 2};
  o.cores_per_node = 1;
  // As measured: 2 + 10 + 4 + 1 on one core; 2 + 10 + 2 + 1 on two.
  std::string r = ProjectMakespan(t / "ws", o);
  EXPECT_NE(r.find("| 1 | 17.0 |"), std::string::npos) << r;
  EXPECT_NE(r.find("| 2 | 15.0 |"), std::string::npos) << r;
  // Eight images, linear: 4 + 20 + 8 + 2 on one core, 4 + 20 + 4 + 2 on two.
  o.images = 8;
  r = ProjectMakespan(t / "ws", o);
  EXPECT_NE(r.find("| 1 | 34.0 |"), std::string::npos) << r;
  EXPECT_NE(r.find("| 2 | 30.0 |"), std::string::npos) << r;
  EXPECT_NE(r.find("Critical path (every task of a phase at once, phases one after another): 27.0 s"), std::string::npos) << r;
}

// A run with start and end times: the gap between phases is the cluster's start latency, added
// once per task; several units to a task wait it once.
TEST(Makespan, TheMeasuredStartLatencyIsPaidOncePerTask) {
  test::TempDir t("makespan-latency");
  fs::create_directories(t / "ws/ingest");
  nlohmann::json frames = {{"frames", nlohmann::json::array()}};
  for (int i = 0; i < 4; ++i) frames["frames"].push_back({{"name", std::to_string(i)}});
  WriteJsonFile(t / "ws/ingest/frames.json", frames);
  const auto rec = [](int unit, double start, double end) { return nlohmann::json{{"unit", unit}, {"start", start}, {"end", end}, {"seconds", end - start}}; };
  // One core: ingest 0-2, mapping 3-13, four 1 s photometric units each 1 s after the one
  // before, the finish 22-23: every gap is 1 s.
  nlohmann::json per_frame = nlohmann::json::array();
  for (int i = 0; i < 4; ++i) per_frame.push_back(rec(i, 14.0 + 2 * i, 15.0 + 2 * i));
  const nlohmann::json m = {{"stages",
                             {{"ingest", {{"status", "done"}, {"units", {{"finish", {rec(0, 0, 2)}}}}}},
                              {"core",
                               {{"status", "done"},
                                {"units", {{"mapping", {rec(0, 3, 13)}}, {"photometric", per_frame}, {"finish", {rec(0, 22, 23)}}}}}}}}};
  WriteJsonFile(t / "ws/manifest.json", m);
  MakespanOptions o;
  o.nodes = {1};
  o.cores_per_node = 1;
  std::string r = ProjectMakespan(t / "ws", o);
  EXPECT_NE(r.find("Start latency added to every task: 1.00 s (the median of 3 gaps"), std::string::npos) << r;
  // (2+1) + (10+1) + 4 x (1+1) + (1+1)
  EXPECT_NE(r.find("| 1 | 24.0 |"), std::string::npos) << r;
  EXPECT_NE(r.find("its units took 23.0 s from the first start to the last end; the model gives 24.0 s"), std::string::npos) << r;
  // Two units to a task: 2 x (2+1) for the photometric phase.
  o.units_per_task = 2;
  r = ProjectMakespan(t / "ws", o);
  EXPECT_NE(r.find("| 1 | 22.0 |"), std::string::npos) << r;
  // A latency given, none measured.
  o.units_per_task = 1;
  o.job_latency = 0;
  r = ProjectMakespan(t / "ws", o);
  EXPECT_NE(r.find("| 1 | 17.0 |"), std::string::npos) << r;
}
