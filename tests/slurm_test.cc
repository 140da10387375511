// The Slurm executor on a real cluster: tests/slurm/one_node_cluster.sh starts a one-node one and
// runs this program with SLURM_CONF set (test.sh's slurm tier). Without a cluster every test
// skips, loudly.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "scene/json_utils.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {

bool HaveCluster() {
  static const bool have = std::getenv("SLURM_CONF") && std::system("sinfo -h -o %T 2>/dev/null | grep -q idle") == 0;
  return have;
}

#define DAGE_REQUIRE_SLURM()                                                                                          \
  do {                                                                                                                \
    if (!HaveCluster()) {                                                                                             \
      std::fprintf(stderr, "\n*** SKIPPED: no Slurm cluster answers (SLURM_CONF unset or no idle node); run it "      \
                           "through tests/slurm/one_node_cluster.sh run ... (test.sh does, as root) ***\n\n");        \
      GTEST_SKIP() << "no Slurm cluster";                                                                             \
    }                                                                                                                 \
  } while (0)

std::string Images() { return test::CachedSceneDir(320, 240, 6) + "/images"; }
// Every stage, the Poisson mesh included.
std::string Args(const std::string& ws) { return "reconstruct " + Images() + " -o " + ws; }

// Every output of every stage with its checksum.
std::map<std::string, std::string> Checksums(const std::string& ws) {
  std::map<std::string, std::string> out;
  const auto m = ReadJsonFile(ws + "/manifest.json");
  for (const auto& [stage, st] : m["stages"].items())
    for (const auto& [file, digest] : st["outputs"].items()) out[file] = digest.get<std::string>();
  return out;
}

// The local run every Slurm run is compared with (computed once per program).
const std::map<std::string, std::string>& LocalChecksums() {
  static const std::map<std::string, std::string> sums = [] {
    static test::TempDir t("slurm-local");
    std::string out;
    EXPECT_EQ(test::RunDage(Args(t / "ws"), &out), 0) << out;
    return Checksums(t / "ws");
  }();
  return sums;
}

void ExpectSameOutputs(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b) {
  ASSERT_EQ(a.size(), b.size());
  int same = 0;
  for (const auto& [file, digest] : a) {
    ASSERT_TRUE(b.count(file)) << file;
    EXPECT_EQ(digest, b.at(file)) << file;
    same += digest == b.at(file);
  }
  std::printf("%d of %zu outputs identical to the local run\n", same, a.size());
}

// A command's output, without its last newline.
std::string Shell(const std::string& cmd) {
  std::string text;
  FILE* p = popen(cmd.c_str(), "r");
  char buf[4096];
  size_t n;
  while (p && (n = fread(buf, 1, sizeof buf, p)) > 0) text.append(buf, n);
  if (p) pclose(p);
  while (!text.empty() && text.back() == '\n') text.pop_back();
  return text;
}

// The most units of one phase that ran at the same time, from their records' start and end.
int MostAtOnce(const nlohmann::json& units) {
  std::vector<std::pair<double, int>> events;
  for (const auto& u : units) events.push_back({u["start"].get<double>(), 1}), events.push_back({u["end"].get<double>(), -1});
  std::sort(events.begin(), events.end());
  int now = 0, most = 0;
  for (const auto& [t, d] : events) most = std::max(most, now += d);
  return most;
}

}  // namespace

TEST(Slurm, ARunThroughJobArraysMatchesTheLocalRunChecksumForChecksum) {
  DAGE_REQUIRE_SLURM();
  const auto& local = LocalChecksums();
  test::TempDir t("slurm-run");
  std::string out;
  // Matching in three blocks of pairs and fusion in three groups of frames here (one of each for
  // the local run), and three units to an array task: the outputs must not depend on how the
  // work was dealt out.
  ASSERT_EQ(test::RunDage(Args(t / "ws") + " --executor slurm --Core.images_per_matching_unit 2 --Fuse.frames_per_unit 2 --slurm-units-per-task 3 -v", &out),
            0)
      << out;
  ExpectSameOutputs(local, Checksums(t / "ws"));
  // The core's units: features per frame, three matching blocks, one mapping, a photometric and
  // a geometric map per frame, and on a node with several CPUs, per-frame units side by side.
  const auto units = ReadJsonFile(t / "ws/manifest.json")["stages"]["core"]["units"];
  EXPECT_EQ(units["features"].size(), 6u);
  EXPECT_EQ(units["pairs"].size(), 1u);
  EXPECT_EQ(units["matching"].size(), 3u);
  EXPECT_EQ(units["mapping"].size(), 1u);
  EXPECT_EQ(units["photometric"].size(), 6u);
  EXPECT_EQ(units["geometric"].size(), 6u);
  EXPECT_EQ(ReadJsonFile(t / "ws/manifest.json")["stages"]["fuse"]["units"]["frames"].size(), 3u);
  // Two tasks of three photometric units each: units 0-2, then 3-5.
  for (int i = 0; i < int(units["photometric"].size()); ++i) EXPECT_EQ(units["photometric"][i]["task_first"], i / 3 * 3) << i;
  const int cpus = int(std::thread::hardware_concurrency());
  const int at_once = MostAtOnce(units["photometric"]);
  std::printf("photometric units at once: %d (CPUs %d)\n", at_once, cpus);
  if (cpus >= 2) {
    EXPECT_GE(at_once, 2);
  }
}

// A workspace the compute nodes do not see: an sbatch in front of the real one gives the probe
// job a command that looks for the driver's marker under another root, as on a node that does
// not mount the workspace. The run stops before its first stage, with one line naming the
// workspace and the fix, and a non-zero exit.
TEST(Slurm, AWorkspaceTheNodesDoNotSeeStopsTheRunNamingIt) {
  DAGE_REQUIRE_SLURM();
  test::TempDir t("slurm-unshared");
  std::string real;
  {
    FILE* p = popen("command -v sbatch", "r");
    char buf[512] = {0};
    if (p && fgets(buf, sizeof buf, p)) real = buf;
    if (p) pclose(p);
    real.erase(std::remove(real.begin(), real.end(), '\n'), real.end());
  }
  ASSERT_FALSE(real.empty());
  const std::string bin = t / "bin";
  fs::create_directories(bin);
  {
    std::ofstream f(bin + "/sbatch");
    f << "#!/bin/bash\n"
         "probe=0\n"
         "for a in \"$@\"; do [ \"$a\" = --job-name=dage-probe ] && probe=1; done\n"
         "[ $probe = 1 ] || exec " << real << " \"$@\"\n"
         "args=(); skip=0\n"
         "for a in \"$@\"; do\n"
         "  if [ $skip = 1 ]; then skip=0; continue; fi\n"
         "  if [ \"$a\" = --wrap ]; then skip=1; continue; fi\n"
         "  args+=(\"$a\")\n"
         "done\n"
         "exec " << real << " \"${args[@]}\" --wrap 'test -r /nonexistent-mount/.slurm-probe'\n";
  }
  fs::permissions(bin + "/sbatch", fs::perms::owner_all);
  const std::string ws = t / "ws";
  std::string out;
  int rc = -1;
  {
    const std::string cmd = "PATH=" + bin + ":$PATH " + test::DageBinary() + " " + Args(ws) + " --executor slurm 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    ASSERT_TRUE(p);
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    const int status = pclose(p);
    rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::printf("%s", out.c_str());
  EXPECT_NE(rc, 0) << out;
  EXPECT_NE(out.find("is not visible from the Slurm compute nodes"), std::string::npos) << out;
  EXPECT_NE(out.find(ws), std::string::npos) << out;
  EXPECT_NE(out.find("every node mounts"), std::string::npos) << out;
  // Nothing ran: the first stage is recorded as failed, with the reason and no outputs, and no
  // stage after it.
  const auto stages = ReadJsonFile(ws + "/manifest.json")["stages"];
  EXPECT_EQ(stages.size(), 1u) << stages.dump();
  EXPECT_EQ(stages["ingest"]["status"], "failed") << stages.dump();
  EXPECT_TRUE(stages["ingest"]["outputs"].empty()) << stages.dump();
}

TEST(Slurm, ACancelledTaskIsResubmittedWhileTheLaterStagesWaitInTheQueueAndTheResultStaysTheSame) {
  DAGE_REQUIRE_SLURM();
  const auto& local = LocalChecksums();
  test::TempDir t("slurm-cancel");
  std::string out;
  int rc = -1;
  std::thread driver([&] { rc = test::RunDage(Args(t / "ws") + " --executor slurm -v", &out); });
  // Cancel the first photometric task seen running; the queue then also holds every later
  // stage's jobs (eval has no ground truth here, so it is skipped), waiting on the ones before
  // them.
  bool cancelled = false;
  std::string queue;
  for (int i = 0; i < 600 && !cancelled; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const std::string task = Shell("squeue -h -t RUNNING -n dage-core-photometric -o %i 2>/dev/null | head -1");
    if (task.empty()) continue;
    queue = Shell("squeue -h -o '%j %T %r' 2>/dev/null");
    cancelled = std::system(("scancel " + task).c_str()) == 0;
    std::printf("cancelled task %s; the queue then:\n%s\n", task.c_str(), queue.c_str());
  }
  driver.join();
  ASSERT_TRUE(cancelled) << "no photometric task was seen running\n" << out;
  for (const char* job : {"dage-core-geometric", "dage-core-finish", "dage-fuse-plan", "dage-fuse-frames", "dage-fuse-finish", "dage-mesh-plan",
                          "dage-mesh-finish", "dage-export-plan", "dage-export-finish"})
    EXPECT_NE(queue.find(std::string(job) + " PENDING Dependency"), std::string::npos) << job << " not waiting in the queue:\n" << queue;
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("resubmitting"), std::string::npos) << out;
  ExpectSameOutputs(local, Checksums(t / "ws"));
}

TEST(Slurm, AUnitThatAlwaysFailsStopsTheRunNamingItAndItsLog) {
  DAGE_REQUIRE_SLURM();
  test::TempDir t("slurm-fail");
  std::string out;
  // Every run of geometric unit 2 kills itself (the tasks inherit the driver's environment).
  ASSERT_EQ(setenv("DAGE_FAULT", "core:geometric=2", 1), 0);
  const int rc = test::RunDage(Args(t / "ws") + " --executor slurm --slurm-max-attempts 2", &out);
  unsetenv("DAGE_FAULT");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("core unit geometric:2: failed 2 times on Slurm; its log: "), std::string::npos) << out;
  EXPECT_NE(out.find("/logs/geometric-2.log"), std::string::npos) << out;
  // The units that finished are kept for the next run.
  EXPECT_EQ(ReadJsonFile(t / "ws/manifest.json")["stages"]["core"]["status"], "failed");
}

// A chunked core: one unit per chunk (each in its sub-workspace), then the stitching; the same
// outputs as the local run, which solves the chunks side by side in one process.
TEST(Slurm, AChunkedCoreRunsOneUnitPerChunkAndMatchesTheLocalRun) {
  DAGE_REQUIRE_SLURM();
  const std::string args = "reconstruct " + test::CachedSceneDir(320, 240, 12) + "/images --chunk 8 --overlap 4 --sparse-only --mesh none -o ";
  test::TempDir l("slurm-chunked-local"), t("slurm-chunked");
  std::string out;
  ASSERT_EQ(test::RunDage(args + (l / "ws"), &out), 0) << out;
  ASSERT_EQ(test::RunDage(args + (t / "ws") + " --executor slurm -v", &out), 0) << out;
  ExpectSameOutputs(Checksums(l / "ws"), Checksums(t / "ws"));
  const auto units = ReadJsonFile(t / "ws/manifest.json")["stages"]["core"]["units"];
  EXPECT_EQ(units["chunks"].size(), 2u);
  EXPECT_EQ(ReadJsonFile(t / "ws/core/report.json")["chunk_graph"]["chunks"].size(), 2u);
}

// A driver killed outright leaves its jobs in the queue, where they go on writing into the
// workspace. The next run of the same command cancels them before it reads the workspace,
// keeps what they finished, and ends with the local run's outputs and an empty queue.
TEST(Slurm, ARunAfterAKilledDriverCancelsItsJobsAndFinishesWithTheSameResult) {
  DAGE_REQUIRE_SLURM();
  const auto& local = LocalChecksums();
  test::TempDir t("slurm-killed-driver");
  const std::string ws = t / "ws", images = Images();
  const pid_t pid = fork();
  if (pid == 0) {
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    dup2(null, 2);
    execl(test::DageBinary().c_str(), "dage", "reconstruct", images.c_str(), "-o", ws.c_str(), "--executor", "slurm", (char*)nullptr);
    _exit(127);
  }
  bool running = false;
  for (int i = 0; i < 600 && !running; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    running = !Shell("squeue -h -t RUNNING -n dage-core-photometric -o %i 2>/dev/null").empty();
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(running) << "no photometric task was seen running";
  const std::string left = Shell("squeue -h -o %j 2>/dev/null");
  std::printf("left in the queue by the killed driver:\n%s\n", left.c_str());
  EXPECT_NE(left.find("dage-export-finish"), std::string::npos) << left;
  EXPECT_TRUE(fs::exists(ws + "/.slurm-jobs.json"));
  std::string out;
  ASSERT_EQ(test::RunDage(Args(ws) + " --executor slurm -v", &out), 0) << out;
  EXPECT_NE(out.find("that an earlier run of " + ws + " left in the queue"), std::string::npos) << out;
  ExpectSameOutputs(local, Checksums(ws));
  EXPECT_FALSE(fs::exists(ws + "/.slurm-jobs.json"));
  EXPECT_EQ(Shell("squeue -h -o %j 2>/dev/null"), "");
}
