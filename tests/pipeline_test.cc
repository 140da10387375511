// Workspace manifest, resume and invalidation, interrupted stages, the demo command.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <sstream>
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
  // Start the core and kill it after its third frame of work (fault injection, no timing).
  const pid_t pid = fork();
  if (pid == 0) {
    setenv("DAGE_FAULT", "core:frame=3", 1);
    execl(test::DageBinary().c_str(), "dage", "reconstruct", Images().c_str(), "-o", ws.c_str(), "--until", "core", (char*)nullptr);
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  const bool started = fs::exists(ws + "/core.partial");
  ASSERT_TRUE(started) << "the core stage never started";
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the fault point was not reached";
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

// The options model on the command line: a run from a config file equals the same run from
// flags, checksum for checksum; every option is listed; global flags go anywhere.
TEST(Cli, ConfigFileRunEqualsFlagsRun) {
  test::TempDir t("cfg");
  std::string out;
  const std::string common = "reconstruct " + Images() + " --until export --mesh none --format colmap-txt";
  ASSERT_EQ(test::RunDage(common + " -o " + (t / "flags") + " --sparse-only --voxel 0.01 --Fuse.outlier_std 3 --max-features 4000", &out), 0)
      << out;
  ASSERT_EQ(test::RunDage("options --json", &out), 0);
  nlohmann::json cfg = nlohmann::json::parse(out);
  cfg["Classical"]["dense"] = false;
  cfg["Fuse"]["voxel_size_rel"] = 0.01;
  cfg["Fuse"]["outlier_std"] = 3.0;
  cfg["Features"]["max_features"] = 4000;
  WriteFileAtomically(t / "run.json", cfg.dump(1));
  ASSERT_EQ(test::RunDage(common + " -o " + (t / "file") + " --config-file " + (t / "run.json"), &out), 0) << out;
  const auto a = Manifest(t / "flags"), b = Manifest(t / "file");
  size_t compared = 0;
  for (const std::string stage : {"ingest", "core", "fuse", "export"}) {
    EXPECT_EQ(a["stages"][stage]["params"], b["stages"][stage]["params"]) << stage;
    for (const auto& [rel, sum] : a["stages"][stage]["outputs"].items()) {
      if (rel.find("report.json") != std::string::npos) continue;  // holds timings
      EXPECT_EQ(b["stages"][stage]["outputs"].value(rel, ""), sum.get<std::string>()) << rel;
      ++compared;
    }
  }
  EXPECT_GT(compared, 10u);
  // A flag given with the config file overrides it.
  ASSERT_EQ(test::RunDage(common + " -o " + (t / "file") + " --config-file " + (t / "run.json") + " --voxel 0.02 --dry-run", &out), 0) << out;
  EXPECT_NE(out.find("core    up-to-date"), std::string::npos) << out;
  EXPECT_NE(out.find("fuse    would-run"), std::string::npos) << out;
}

TEST(Cli, OptionsListsEveryOption) {
  std::string out;
  ASSERT_EQ(test::RunDage("options", &out), 0);
  size_t listed = 0;
  for (size_t p = out.find("\n  --"); p != std::string::npos; p = out.find("\n  --", p + 1)) ++listed;
  std::string json;
  ASSERT_EQ(test::RunDage("options --json", &json), 0);
  size_t fields = 0;
  const nlohmann::json parsed = nlohmann::json::parse(json);
  for (auto it = parsed.begin(); it != parsed.end(); ++it) fields += it.value().size();
  EXPECT_EQ(listed + (out.rfind("  --", 0) == 0 ? 1 : 0), fields);
  EXPECT_GT(fields, 100u);
  for (const char* name : {"--PatchMatch.geom_max_reproj_px", "--Mapper.pnp_error_px", "--Mapper.ba_max_iterations", "--PatchMatch.sigma_color",
                           "--Fuse.icp_max_translation_rel", "--Ingest.min_side", "--Dage.weights", "--Eval.gt", "(alias --mvs-scale)"})
    EXPECT_NE(out.find(name), std::string::npos) << name;
}

TEST(Cli, GlobalFlagsBeforeOrAfterTheSubcommand) {
  test::TempDir t("flags");
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "a") + " --until ingest -v", &out), 0) << out;
  EXPECT_NE(out.find("stage ingest: running"), std::string::npos) << "-v after the subcommand: " << out;
  ASSERT_EQ(test::RunDage("-vv reconstruct " + Images() + " -o " + (t / "b") + " --until ingest --threads 1", &out), 0) << out;
  EXPECT_NE(out.find("stage ingest: running"), std::string::npos) << "-vv before the subcommand: " << out;
  ASSERT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "c") + " --until ingest", &out), 0) << out;
  EXPECT_EQ(out.find("stage ingest: running"), std::string::npos) << "quiet by default: " << out;
}

TEST(Cli, BadOptionValuesNameTheOption) {
  test::TempDir t("badopt");
  std::string out;
  EXPECT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "a") + " --intrinsics " + t.path(), &out), 2) << out;
  EXPECT_NE(out.find("matches no known ground-truth layout"), std::string::npos) << out;  // a folder is read as a dataset
  EXPECT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "a") + " --PatchMatch.scale abc", &out), 2) << out;
  EXPECT_NE(out.find("--PatchMatch.scale"), std::string::npos) << out;
  EXPECT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "a") + " --mesh cubes", &out), 2) << out;
  EXPECT_NE(out.find("Mesh.method"), std::string::npos) << out;
  WriteFileAtomically(t / "bad.json", R"({"Fuse": {"voxel": 1}})");
  EXPECT_EQ(test::RunDage("reconstruct " + Images() + " -o " + (t / "a") + " --config-file " + (t / "bad.json"), &out), 2) << out;
  EXPECT_NE(out.find("Fuse.voxel"), std::string::npos) << out;
}

TEST(Cli, IngestNamesTheFilesItDoesNotRead) {
  test::TempDir t("ignored");
  fs::copy(Images(), t / "in");
  WriteFileAtomically(t / "in/notes.txt", "not an image");
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + (t / "in") + " -o " + (t / "ws") + " --until ingest", &out), 0) << out;
  EXPECT_NE(out.find("ignored 1 file(s) that are not images: notes.txt"), std::string::npos) << out;
}

// A COLMAP model handed back (COLMAP's densify-an-existing-reconstruction use): the exported
// sparse model of one run, given as --from-colmap with --images, reproduces that run's poses,
// and a distorted COLMAP camera is taken as known intrinsics with its lens.
TEST(Interop, FromColmapKeepsTheModelsPoses) {
  const std::string scene = test::CachedSceneDir(320, 240, 10);
  test::TempDir t("from_colmap");
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + scene + "/images -o " + (t / "a") + " --Classical.dense false --mesh none --format colmap-txt", &out), 0) << out;
  ASSERT_EQ(test::RunDage("reconstruct --from-colmap " + (t / "a/export/sparse_txt/0") + " --images " + scene + "/images -o " + (t / "b") +
                              " --Classical.dense false --mesh none --format colmap-txt",
                          &out),
            0)
      << out;
  const auto a = ReadJsonFile(t / "a/core/prediction.json"), b = ReadJsonFile(t / "b/core/prediction.json");
  ASSERT_EQ(a["frames"].size(), b["frames"].size());
  for (size_t i = 0; i < a["frames"].size(); ++i) {
    const auto pa = a["frames"][i]["pose_c2w"].get<std::vector<std::vector<double>>>(), pb = b["frames"][i]["pose_c2w"].get<std::vector<std::vector<double>>>();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) EXPECT_NEAR(pa[r][c], pb[r][c], 1e-6) << "frame " << i;
  }
  // The same model with another radial distortion coefficient: taken as known intrinsics, lens
  // included, and the exported cameras carry it unchanged.
  std::filesystem::create_directories(t / "distorted");
  for (const char* f : {"images.txt", "points3D.txt"}) std::filesystem::copy_file(t / ("a/export/sparse_txt/0/" + std::string(f)), t / ("distorted/" + std::string(f)));
  std::string cams = ReadFile(t / "a/export/sparse_txt/0/cameras.txt"), edited;
  std::istringstream lines(cams);
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty() && line[0] != '#') {
      std::istringstream w(line);
      std::string id, model, width, height;
      std::vector<std::string> p;
      w >> id >> model >> width >> height;
      for (std::string v; w >> v;) p.push_back(v);
      // PINHOLE when the estimated lens was not supported by the views, else SIMPLE_RADIAL.
      ASSERT_TRUE(model == "PINHOLE" || model == "SIMPLE_RADIAL") << line;
      const bool pinhole = model == "PINHOLE";
      line = id + " SIMPLE_RADIAL " + width + " " + height + " " + p[0] + " " + p[pinhole ? 2 : 1] + " " + p[pinhole ? 3 : 2] + " 0.05";
    }
    edited += line + "\n";
  }
  WriteFileAtomically(t / "distorted/cameras.txt", edited);
  ASSERT_EQ(test::RunDage("reconstruct --from-colmap " + (t / "distorted") + " --images " + scene + "/images -o " + (t / "c") +
                              " --Classical.dense false --mesh none --format colmap-txt",
                          &out),
            0)
      << out;
  const std::string exported = ReadFile(t / "c/export/sparse_txt/0/cameras.txt");
  EXPECT_NE(exported.find(" SIMPLE_RADIAL "), std::string::npos) << exported;
  EXPECT_NE(exported.find(" 0.05"), std::string::npos) << exported;
}

// README's first command: the demo renders its scene, runs every stage and every export format,
// and its evaluation holds the numbers the demo is meant to show.
TEST(Demo, RunsEveryStageAndEveryFormatAndMeetsItsAccuracy) {
  test::TempDir t("demo");
  std::string out;
  ASSERT_EQ(test::RunDage("demo -o " + (t / "ws"), &out), 0) << out;
  for (const char* p : {"export/sparse/0/images.bin", "export/dense/stereo/patch-match.cfg", "export/bundler/bundle.out", "export/scene.glb",
                        "mesh/mesh.ply", "eval/report.html"})
    EXPECT_TRUE(fs::exists(t / ("ws/" + std::string(p)))) << p;
  const auto s = ReadJsonFile(t / "ws/eval/summary.json");
  EXPECT_EQ(s["poses"]["registered"].get<int>(), s["poses"]["total"].get<int>());
  EXPECT_LT(s["poses"]["ate_rmse_rel_extent"].get<double>(), 1e-3);
  EXPECT_GT(s["cloud"]["fscore"].get<double>(), 0.8);
}
