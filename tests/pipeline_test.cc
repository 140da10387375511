// Workspace manifest, resume and invalidation, interrupted stages, the demo command.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "base/atomic_file.h"
#include "base/content_hash.h"
#include "scene/json_utils.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {
std::string Images() { return test::CachedSceneDir(320, 240, 6) + "/images"; }
nlohmann::json Manifest(const std::string& ws) { return ReadJsonFile(ws + "/manifest.json"); }
std::string Finished(const std::string& ws, const std::string& stage) { return Manifest(ws)["stages"][stage].value("finished", ""); }
}  // namespace

TEST(Workspace, RerunWithSameParametersDoesNoWork) {
  test::TempDir t("ws");
  const std::string ws = t / "ws";
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --sparse-only --until core", &out), 0) << out;
  const auto m1 = Manifest(ws);
  EXPECT_EQ(m1["stages"]["ingest"]["status"], "done");
  EXPECT_EQ(m1["stages"]["core"]["status"], "done");
  EXPECT_FALSE(m1["stages"]["core"]["outputs"].empty());
  for (const auto& [rel, sum] : m1["stages"]["core"]["outputs"].items()) EXPECT_EQ(HashFile(ws + "/" + rel), sum.get<std::string>());
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --sparse-only --until core", &out), 0) << out;
  EXPECT_NE(out.find("core    up-to-date"), std::string::npos) << out;
  EXPECT_NE(out.find("ingest  up-to-date"), std::string::npos) << out;
  EXPECT_EQ(Manifest(ws)["stages"]["core"]["finished"], m1["stages"]["core"]["finished"]);
}

TEST(Workspace, ChangedParameterInvalidatesThatStageAndLater) {
  test::TempDir t("ws");
  const std::string ws = t / "ws";
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --sparse-only --mesh none --until fuse", &out), 0) << out;
  const std::string ingest_key = Manifest(ws)["stages"]["ingest"]["key"];
  const std::string core_key = Manifest(ws)["stages"]["core"]["key"];
  const std::string fuse_key = Manifest(ws)["stages"]["fuse"]["key"];
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --sparse-only --mesh none --until fuse --max-features 3000", &out), 0) << out;
  EXPECT_NE(out.find("ingest  up-to-date"), std::string::npos) << out;
  EXPECT_NE(out.find("core    ran"), std::string::npos) << out;
  EXPECT_NE(out.find("fuse    ran"), std::string::npos) << out;
  EXPECT_EQ(Manifest(ws)["stages"]["ingest"]["key"], ingest_key);
  EXPECT_NE(Manifest(ws)["stages"]["core"]["key"], core_key);
  EXPECT_NE(Manifest(ws)["stages"]["fuse"]["key"], fuse_key);
  // --from re-runs a stage even when nothing changed.
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --sparse-only --mesh none --until fuse --max-features 3000 --from fuse", &out), 0);
  EXPECT_NE(out.find("core    up-to-date"), std::string::npos) << out;
  EXPECT_NE(out.find("fuse    ran"), std::string::npos) << out;
}

TEST(Workspace, TamperedOutputIsRecomputed) {
  test::TempDir t("ws");
  const std::string ws = t / "ws";
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --sparse-only --until core", &out), 0) << out;
  WriteFileAtomically(ws + "/core/prediction.json", "{}");
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --sparse-only --until core", &out), 0) << out;
  EXPECT_NE(out.find("core    ran"), std::string::npos) << out;
}

TEST(Workspace, KillMidStageLeavesNoCompleteLookingOutputAndResumes) {
  test::TempDir t("ws");
  const std::string ws = t / "ws";
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --until ingest", &out), 0) << out;
  // Start the core (dense, several seconds) and SIGKILL it part-way.
  const pid_t pid = fork();
  if (pid == 0) {
    execl(test::DageBinary().c_str(), "dage", "reconstruct", Images().c_str(), "-o", ws.c_str(), "--until", "core", (char*)nullptr);
    _exit(127);
  }
  bool started = false;
  for (int i = 0; i < 600 && !started; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    started = fs::exists(ws + "/core.partial");
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(started) << "the core stage never started";
  ASSERT_TRUE(WIFSIGNALED(status)) << "the core finished before the kill; make the scene larger";
  EXPECT_FALSE(fs::exists(ws + "/core/prediction.json"));
  EXPECT_NE(Manifest(ws)["stages"].value("core", nlohmann::json::object()).value("status", ""), "done");
  const std::string ingest_finished = Finished(ws, "ingest");
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --until core --sparse-only", &out), 0) << out;
  EXPECT_NE(out.find("ingest  up-to-date"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(ws + "/core/prediction.json"));
  EXPECT_FALSE(fs::exists(ws + "/core.partial"));
  EXPECT_EQ(Finished(ws, "ingest"), ingest_finished);
}

TEST(Workspace, NewerManifestIsRefused) {
  test::TempDir t("ws");
  fs::create_directories(t / "ws");
  WriteFileAtomically(t / "ws/manifest.json", R"({"manifest_version": 99, "stages": {}})");
  std::string out;
  EXPECT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "ws") + " --until ingest", &out), 2);
  EXPECT_NE(out.find("newer dage"), std::string::npos) << out;
}

TEST(Cli, HelpAndVersion) {
  std::string out;
  EXPECT_EQ(test::RunDage("--version", &out), 0);
  EXPECT_NE(out.find("dage "), std::string::npos);
  EXPECT_EQ(test::RunDage("--help", &out), 0);
  EXPECT_NE(out.find("reconstruct"), std::string::npos);
  EXPECT_EQ(test::RunDage("fuse --help", &out), 0);
  EXPECT_NE(out.find("--conf"), std::string::npos);
}

TEST(Workspace, SigintStopsAtAFrameBoundaryWithAResumeHint) {
  test::TempDir t("ws");
  const std::string ws = t / "ws";
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --until ingest", &out), 0) << out;
  int pipefd[2];
  ASSERT_EQ(pipe(pipefd), 0);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(pipefd[1], 2);
    close(pipefd[0]);
    execl(test::DageBinary().c_str(), "dage", "reconstruct", Images().c_str(), "-o", ws.c_str(), "--until", "core", (char*)nullptr);
    _exit(127);
  }
  close(pipefd[1]);
  for (int i = 0; i < 600 && !fs::exists(ws + "/core.partial"); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  kill(pid, SIGINT);
  std::string err;
  char buf[4096];
  ssize_t n;
  while ((n = read(pipefd[0], buf, sizeof buf)) > 0) err.append(buf, size_t(n));
  close(pipefd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << "dage died from the signal instead of stopping cleanly";
  EXPECT_NE(WEXITSTATUS(status), 0);
  EXPECT_NE(err.find("re-run the same command"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(ws + "/core/prediction.json"));
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + ws + " --until core --sparse-only", &out), 0) << out;
  EXPECT_NE(out.find("ingest  up-to-date"), std::string::npos) << out;
}

// A damaged manifest (found by the fuzzer: a stage without outputs was read through a dangling
// reference) is refused with the file named, not followed.
TEST(Workspace, DamagedManifestIsRefusedWithTheFileNamed) {
  test::TempDir t("ws-bad");
  fs::create_directories(t / "ws");
  for (const std::string body : {R"({"manifest_version": 1, "stages": {"core": 3}})", R"({"manifest_version": "x", "stages": {}})",
                                 R"({"manifest_version": 1, "stages": {"core": {"status": "done", "key": 5}}})",
                                 R"({"manifest_version": 1, "stages": {"core": {"status": "done", "outputs": {"../../etc/passwd": "0"}}}})", "[1, 2]"}) {
    WriteFileAtomically(t / "ws/manifest.json", body);
    std::string out;
    EXPECT_NE(test::RunDage("reconstruct " + Images() + " -o " + (t / "ws") + " --until ingest", &out), 0) << body;
    EXPECT_NE(out.find("manifest.json"), std::string::npos) << out;
  }
  // A stage recorded without outputs is simply not up to date.
  WriteFileAtomically(t / "ws/manifest.json", R"({"manifest_version": 1, "stages": {"ingest": {"status": "done", "key": "k"}}})");
  std::string out;
  EXPECT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "ws") + " --until ingest", &out), 0) << out;
  EXPECT_NE(out.find("ingest  ran"), std::string::npos) << out;
}
