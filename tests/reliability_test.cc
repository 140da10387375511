// Crash safety: `dage reconstruct` killed with SIGKILL at random points in its stages, then
// resumed, must finish with outputs identical (SHA-256) to an uninterrupted run, never redoing a
// stage that had finished.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "scene/atomic_file.h"
#include "scene/json_utils.h"
#include "tests/test_util.h"

namespace fs = std::filesystem;
using namespace dage;

namespace {

const std::vector<std::string> kStages = {"ingest", "core", "refine", "fuse", "mesh", "export", "eval"};

std::vector<std::string> Args(const std::string& ws) {
  const std::string scene = test::CachedSceneDir(320, 240, 6);
  return {"reconstruct", scene + "/images", "-o", ws, "--refine", "--format", "colmap-bin,colmap-txt,ply", "--gt", scene};
}

std::string Join(const std::vector<std::string>& a) {
  std::string s;
  for (size_t i = 0; i < a.size(); ++i) s += (i ? " " : "") + a[i];
  return s;
}

pid_t Spawn(const std::vector<std::string>& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv{const_cast<char*>("dage")};
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    // Quiet: the parent only looks at the workspace.
    freopen("/dev/null", "w", stdout);
    freopen("/dev/null", "w", stderr);
    execv(test::DageBinary().c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

// Output checksums of every finished stage, as the manifest records them, excluding reports
// (they hold timings).
std::map<std::string, std::string> OutputChecksums(const std::string& ws) {
  std::map<std::string, std::string> out;
  const auto m = ReadJsonFile(ws + "/manifest.json");
  for (const auto& [stage, s] : m["stages"].items()) {
    if (s.value("status", "") != "done") continue;
    for (const auto& [rel, sum] : s["outputs"].items()) {
      if (rel.find("report") != std::string::npos) continue;
      EXPECT_EQ(Sha256File(ws + "/" + rel), sum.get<std::string>()) << rel << " does not match its recorded checksum";
      out[rel] = sum.get<std::string>();
    }
  }
  return out;
}

std::map<std::string, std::string> FinishedStages(const std::string& ws) {
  std::map<std::string, std::string> out;
  if (!fs::exists(ws + "/manifest.json")) return out;
  const auto m = ReadJsonFile(ws + "/manifest.json");
  for (const auto& [stage, s] : m["stages"].items())
    if (s.value("status", "") == "done") out[stage] = s.value("finished", "") + "/" + s.value("key", "");
  return out;
}

TEST(Reliability, RandomKillsInEveryStageThenResumeGiveIdenticalOutputs) {
  test::TempDir t("kill");
  // Reference: an uninterrupted run, timed stage by stage (--until), to aim the kills.
  const std::string ref_ws = t / "ref";
  std::vector<double> seconds;
  for (const auto& s : kStages) {
    auto a = Args(ref_ws);
    a.push_back("--until");
    a.push_back(s);
    const auto t0 = std::chrono::steady_clock::now();
    std::string out;
    ASSERT_EQ(test::RunDage(Join(a), &out), 0) << out;
    seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  const auto reference = OutputChecksums(ref_ws);
  ASSERT_GT(reference.size(), 10u);

  const std::string ws = t / "ws";
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<double> frac(0.15, 0.85);
  int kills = 0;
  std::set<std::string> killed_in;
  bool finished = false;
  for (int attempt = 0; attempt < 40 && !finished; ++attempt) {
    const auto before = FinishedStages(ws);
    // Aim at a stage still to run, cycling through them; time offsets from the reference run.
    std::vector<size_t> todo;
    for (size_t i = 0; i < kStages.size(); ++i)
      if (!before.count(kStages[i])) todo.push_back(i);
    if (todo.empty()) break;
    const bool last_try = kills >= 12;
    const size_t target = todo[size_t(attempt) % todo.size()];
    double delay = 0;
    for (size_t i : todo)
      if (i < target) delay += seconds[i];
    delay += frac(rng) * seconds[target];
    const pid_t pid = Spawn(Args(ws));
    int status = 0;
    if (!last_try) {
      std::this_thread::sleep_for(std::chrono::duration<double>(delay));
      kill(pid, SIGKILL);
    }
    waitpid(pid, &status, 0);
    const auto after = FinishedStages(ws);
    // A finished stage is never redone: its finish time and key survive every later run.
    for (const auto& [stage, stamp] : before) EXPECT_EQ(after.count(stage) ? after.at(stage) : "", stamp) << stage << " was redone";
    if (WIFSIGNALED(status)) {
      ++kills;
      for (const auto& s : kStages)
        if (!after.count(s)) {
          killed_in.insert(s);
          break;
        }
    } else {
      ASSERT_TRUE(WIFEXITED(status));
      ASSERT_EQ(WEXITSTATUS(status), 0) << "a resumed run failed";
      finished = true;
    }
  }
  ASSERT_TRUE(finished) << "the run never finished after " << kills << " kills";
  EXPECT_GE(kills, 10);
  EXPECT_GE(killed_in.size(), 4u) << "kills landed in too few stages";
  std::string stages;
  for (const auto& s : killed_in) stages += s + " ";
  std::printf("[ reliability ] %d SIGKILLs, landing in stages: %s\n", kills, stages.c_str());
  const auto resumed = OutputChecksums(ws);
  std::string differing;
  for (const auto& [rel, sum] : reference)
    if (!resumed.count(rel) || resumed.at(rel) != sum) differing += rel + " ";
  for (const auto& [rel, sum] : resumed)
    if (!reference.count(rel)) differing += rel + "(extra) ";
  EXPECT_TRUE(differing.empty()) << "resumed outputs differ from the uninterrupted run: " << differing;
}

}  // namespace
