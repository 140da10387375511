// Reliability: (1) `dage reconstruct` killed with SIGKILL at random points in its stages, then
// resumed, must finish with outputs identical (SHA-256) to an uninterrupted run, never redoing a
// stage that had finished; (2) the bad-input suite (25 cases through the command line).
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <signal.h>
#include <poll.h>
#include <sys/inotify.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "base/atomic_file.h"
#include "base/content_hash.h"
#include "scene/json_utils.h"
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include "tests/test_util.h"

namespace fs = std::filesystem;
using namespace dage;

namespace {

const std::vector<std::string> kStages = {"ingest", "core", "refine", "fuse", "mesh", "export", "eval"};

std::vector<std::string> Args(const std::string& ws) {
  const std::string scene = test::CachedSceneDir(320, 240, 6);
  // Half-resolution depth and a coarser voxel keep one full run near 12 s; every stage still runs.
  return {"reconstruct", scene + "/images", "-o", ws, "--refine", "--format", "colmap-bin,colmap-txt,ply", "--gt", scene,
          "--mvs-scale", "0.5", "--voxel", "0.01"};
}

std::string Join(const std::vector<std::string>& a) {
  std::string s;
  for (size_t i = 0; i < a.size(); ++i) s += (i ? " " : "") + a[i];
  return s;
}

pid_t Spawn(const std::vector<std::string>& args, const std::string& fault = "") {
  const pid_t pid = fork();
  if (pid == 0) {
    if (fault.empty()) unsetenv("DAGE_FAULT");
    else setenv("DAGE_FAULT", fault.c_str(), 1);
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
      EXPECT_EQ(HashFile(ws + "/" + rel), sum.get<std::string>()) << rel << " does not match its recorded checksum";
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

// Seconds each finished stage took, as the manifest records them.
std::map<std::string, double> StageSeconds(const std::string& ws) {
  std::map<std::string, double> out;
  const auto m = ReadJsonFile(ws + "/manifest.json");
  for (const auto& [stage, s] : m["stages"].items()) out[stage] = s.value("seconds", 0.0);
  return out;
}

// Watches a workspace folder for the creation of one stage's "<stage>.partial" folder (the first
// thing a stage does), so a kill can be aimed at a point inside that stage however short it is:
// inotify wakes us within microseconds, where polling the file system missed stages of a few ms.
class PartialWatcher {
 public:
  explicit PartialWatcher(const std::string& dir) : fd_(inotify_init1(IN_NONBLOCK | IN_CLOEXEC)) {
    if (fd_ >= 0) wd_ = inotify_add_watch(fd_, dir.c_str(), IN_CREATE | IN_MOVED_TO);
  }
  ~PartialWatcher() {
    if (fd_ >= 0) close(fd_);
  }
  bool ok() const { return fd_ >= 0 && wd_ >= 0; }
  // Waits until `name` is created in the folder or the child exits; true when it was created.
  bool WaitFor(const std::string& name, pid_t child, int* status, bool* reaped) {
    alignas(inotify_event) char buf[4096];
    for (;;) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 5) > 0) {
        const ssize_t n = read(fd_, buf, sizeof(buf));
        for (ssize_t off = 0; off < n;) {
          const auto* ev = reinterpret_cast<const inotify_event*>(buf + off);
          if (ev->len && name == ev->name) return true;
          off += ssize_t(sizeof(inotify_event) + ev->len);
        }
      }
      if (waitpid(child, status, WNOHANG) == child) {
        *reaped = true;
        return false;
      }
    }
  }

 private:
  int fd_ = -1, wd_ = -1;
};

TEST(Reliability, RandomKillsInEveryStageThenResumeGiveIdenticalOutputs) {
  test::TempDir t("kill");
  // Reference: an uninterrupted run; its manifest says how long each stage took, to aim the kills.
  const std::string ref_ws = t / "ref";
  {
    std::string out;
    ASSERT_EQ(test::RunDage(Join(Args(ref_ws)), &out), 0) << out;
  }
  const auto reference = OutputChecksums(ref_ws);
  ASSERT_GT(reference.size(), 10u);
  const auto ref_seconds = StageSeconds(ref_ws);
  for (const auto& s : kStages) ASSERT_GT(ref_seconds.count(s) ? ref_seconds.at(s) : 0.0, 0.0) << s << " has no recorded duration";

  // Each attempt aims at one stage still to run (cycling through them, favouring stages not yet
  // hit): it waits for the stage's .partial folder, then kills at a uniformly random point of the
  // stage's reference duration. A workspace whose run completes is compared with the reference and
  // a fresh one started, until every stage has been hit and at least 12 kills have landed.
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<double> frac(0.0, 1.0);
  int kills = 0, workspaces = 0;
  std::map<std::string, int> killed_in;
  auto all_hit = [&] { return killed_in.size() == kStages.size() && kills >= 12; };
  auto check_identical = [&](const std::string& ws) {
    const auto resumed = OutputChecksums(ws);
    std::string differing;
    for (const auto& [rel, sum] : reference)
      if (!resumed.count(rel) || resumed.at(rel) != sum) differing += rel + " ";
    for (const auto& [rel, sum] : resumed)
      if (!reference.count(rel)) differing += rel + "(extra) ";
    EXPECT_TRUE(differing.empty()) << ws << ": resumed outputs differ from the uninterrupted run: " << differing;
  };
  int attempt = 0;
  for (; attempt < 150 && !all_hit(); ++workspaces) {
    const std::string ws = t / ("ws" + std::to_string(workspaces));
    fs::create_directories(ws);
    for (bool done = false; !done && attempt < 150; ++attempt) {
      const auto before = FinishedStages(ws);
      std::vector<size_t> todo, unhit;
      for (size_t i = 0; i < kStages.size(); ++i)
        if (!before.count(kStages[i])) {
          todo.push_back(i);
          if (!killed_in.count(kStages[i])) unhit.push_back(i);
        }
      // While some stage has never been hit, aim only at such stages; a workspace with none of
      // them left runs to completion (and is compared) so a fresh one can start.
      const bool every_stage_hit = killed_in.size() == kStages.size();
      const auto& pool = every_stage_hit ? todo : unhit;
      const bool aim = !all_hit() && !pool.empty();
      const size_t target = aim ? pool[size_t(attempt) % pool.size()] : 0;
      const std::string partial_name = kStages[target] + ".partial";
      // A killed run leaves its stage's .partial folder behind (the next run discards it when the
      // stage starts); remove it first so its creation means the target stage has started.
      if (aim) fs::remove_all(ws + "/" + partial_name);
      PartialWatcher watcher(ws);
      ASSERT_TRUE(watcher.ok()) << "inotify unavailable";
      const pid_t pid = Spawn(Args(ws));
      int status = 0;
      bool reaped = false;
      if (aim && watcher.WaitFor(partial_name, pid, &status, &reaped)) {
        std::this_thread::sleep_for(std::chrono::duration<double>(frac(rng) * ref_seconds.at(kStages[target])));
        kill(pid, SIGKILL);
      }
      if (!reaped) waitpid(pid, &status, 0);
      const auto after = FinishedStages(ws);
      // A finished stage is never redone: its finish time and key survive every later run.
      for (const auto& [stage, stamp] : before) EXPECT_EQ(after.count(stage) ? after.at(stage) : "", stamp) << stage << " was redone";
      if (WIFSIGNALED(status)) {
        ++kills;
        // The kill landed in the first stage not finished afterwards.
        for (const auto& s : kStages)
          if (!after.count(s)) {
            ++killed_in[s];
            break;
          }
      } else {
        ASSERT_TRUE(WIFEXITED(status));
        ASSERT_EQ(WEXITSTATUS(status), 0) << "a resumed run failed";
        check_identical(ws);
        done = true;
      }
    }
  }
  // The last workspace may have been left killed: let it finish and compare it too.
  {
    const std::string ws = t / ("ws" + std::to_string(workspaces - 1));
    std::string out;
    ASSERT_EQ(test::RunDage(Join(Args(ws)), &out), 0) << out;
    check_identical(ws);
  }
  std::string stages;
  for (const auto& [s, n] : killed_in) stages += s + ":" + std::to_string(n) + " ";
  std::printf("[ reliability ] %d SIGKILLs in %d attempts over %d workspaces, per stage: %s\n", kills, attempt, workspaces, stages.c_str());
  EXPECT_GE(kills, 12);
  EXPECT_EQ(killed_in.size(), kStages.size()) << "kills did not land in every stage: " << stages;
}

// Kills at named points (DAGE_FAULT=STAGE:POINT): as a stage starts, after its n-th frame, and
// with every output written but not yet swapped into place. Each kill is followed by a plain
// re-run: the outputs equal an uninterrupted run's and no finished stage is redone.
TEST(Reliability, FaultInjectionAtNamedPointsThenResumeGivesIdenticalOutputs) {
  test::TempDir t("fault");
  const std::string ref_ws = t / "ref";
  {
    std::string out;
    ASSERT_EQ(test::RunDage(Join(Args(ref_ws)), &out), 0) << out;
  }
  const auto reference = OutputChecksums(ref_ws);
  // Every stage once, alternating its first and its last moment, and two frame counts.
  std::vector<std::string> faults;
  for (size_t i = 0; i < kStages.size(); ++i) faults.push_back(kStages[i] + (i % 2 ? ":end" : ":start"));
  faults.push_back("core:frame=3");
  faults.push_back("fuse:frame=2");
  int n = 0;
  for (const auto& fault : faults) {
    const std::string ws = t / ("ws" + std::to_string(n++));
    // Stages before the faulty one finish; the run dies inside it.
    const pid_t pid = Spawn(Args(ws), fault);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << fault << ": the run was not killed at its fault point";
    const std::string stage = fault.substr(0, fault.find(':'));
    const auto before = FinishedStages(ws);
    EXPECT_FALSE(before.count(stage)) << fault << ": the killed stage is recorded as finished";
    for (const auto& s : kStages) {
      if (s == stage) break;
      EXPECT_TRUE(before.count(s)) << fault << ": earlier stage " << s << " did not finish";
    }
    std::string out;
    ASSERT_EQ(test::RunDage(Join(Args(ws)), &out), 0) << fault << ": resume failed: " << out;
    const auto after = FinishedStages(ws);
    for (const auto& [s, stamp] : before) EXPECT_EQ(after.at(s), stamp) << fault << ": " << s << " was redone";
    EXPECT_EQ(OutputChecksums(ws), reference) << fault << ": resumed outputs differ from the uninterrupted run";
  }
}

// An uninterrupted run into ref, then a run into ws killed by the fault (in the core stage),
// then ws resumed. *kept: the unit files (is_unit) the killed run left in the core's scratch.
void KillInTheCoreAndResume(const std::string& ref_ws, const std::string& ws, const std::string& fault,
                            const std::function<bool(const fs::path&)>& is_unit, int* kept) {
  std::string out;
  ASSERT_EQ(test::RunDage(Join(Args(ref_ws)), &out), 0) << out;
  const pid_t pid = Spawn(Args(ws), fault);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the run was not killed at " << fault;
  *kept = 0;
  for (const auto& e : fs::recursive_directory_iterator(ws + "/core.work")) *kept += is_unit(e.path());
  ASSERT_EQ(test::RunDage(Join(Args(ws)), &out), 0) << "resume failed: " << out;
  EXPECT_FALSE(fs::exists(ws + "/core.work")) << "the stage's scratch outlives the finished stage";
  EXPECT_EQ(OutputChecksums(ws), OutputChecksums(ref_ws)) << "resumed outputs differ from the uninterrupted run";
}

// A kill inside the dense pass, after its fifth frame: the re-run reads those five frames'
// photometric maps back from the stage's scratch and computes only the rest, and its outputs equal
// an uninterrupted run's.
TEST(Reliability, AKilledDensePassRedoesOnlyTheFramesItHadNotFinished) {
  test::TempDir t("fault-mvs");
  int kept = 0;
  KillInTheCoreAndResume(t / "ref", t / "ws", "core:mvs=5", [](const fs::path& p) {
    return p.filename().string().rfind("photometric_", 0) == 0 && p.extension() == ".bin";
  }, &kept);
  EXPECT_EQ(kept, 5) << "the killed run should leave exactly the five finished frames";
  EXPECT_EQ(ReadJsonFile(t / "ref/core/timing.json")["dense_units_reused"].get<int>(), 0);
  EXPECT_EQ(ReadJsonFile(t / "ws/core/timing.json")["dense_units_reused"].get<int>(), 5);
}

// A kill after the fourth frame's features: the re-run reads back the images the killed run had
// finished, and its outputs equal an uninterrupted run's.
TEST(Reliability, AKilledFeaturePassRedoesOnlyTheImagesItHadNotFinished) {
  test::TempDir t("fault-features");
  int kept = 0;
  KillInTheCoreAndResume(t / "ref", t / "ws", "core:features=4", [](const fs::path& p) {
    return p.parent_path().filename() == "features" && p.extension() == ".bin";
  }, &kept);
  EXPECT_GE(kept, 4) << "the killed run should leave the frames it finished";
  EXPECT_EQ(ReadJsonFile(t / "ref/core/timing.json")["sparse_units_reused"].get<int>(), 0);
  EXPECT_EQ(ReadJsonFile(t / "ws/core/timing.json")["sparse_units_reused"].get<int>(), kept);
}

}  // namespace

// ---- Bad-input suite: every case exits non-zero (no crash signal) with exactly one error line
// naming the file or argument, and leaves no complete-looking output. ----------------------------

namespace {

struct BadCase {
  std::string name, args, needle;
  std::vector<std::string> must_not_exist;  // outputs that would look complete
};

cv::Mat Pattern(int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar(x * 7 + y), uchar(y * 5), uchar((x ^ y) * 3));
  return m;
}
std::string Folder(const test::TempDir& t, const std::string& name) {
  fs::create_directories(t / name);
  return t / name;
}

TEST(BadInput, EveryCaseFailsCleanlyWithOneLineNamingTheProblem) {
  test::TempDir t("bad");
  const std::string scene = test::CachedSceneDir(320, 240, 6);
  const std::string cfg = test::SharedDir() + "/dage/tiny-config.json", weights = test::SharedDir() + "/dage/tiny-weights.safetensors";
  const bool have_dage = test::HaveShared("dage/tiny-weights.safetensors");
  std::vector<BadCase> cases;
  auto ws = [&](const std::string& n) { return t / ("ws-" + n); };
  auto recon = [&](const std::string& n, const std::string& input, const std::string& extra, const std::string& needle) {
    cases.push_back({n, "reconstruct " + input + " -o " + ws(n) + " " + extra, needle, {ws(n) + "/ingest/frames.json", ws(n) + "/core/prediction.json"}});
  };
  recon("empty-folder", Folder(t, "empty"), "", "empty");
  { const std::string d = Folder(t, "text"); std::ofstream(d + "/notes.txt") << "x"; recon("non-images", d, "", d); }
  { const std::string d = Folder(t, "tjpg"); cv::imwrite(d + "/a.jpg", Pattern(64, 48)); std::string b = ReadFile(d + "/a.jpg");
    WriteFileAtomically(d + "/a.jpg", b.substr(0, b.size() / 2)); recon("truncated-jpeg", d, "", "a.jpg"); }
  { const std::string d = Folder(t, "tpng"); cv::imwrite(d + "/a.png", Pattern(64, 48)); std::string b = ReadFile(d + "/a.png");
    WriteFileAtomically(d + "/a.png", b.substr(0, b.size() / 2)); recon("truncated-png", d, "", "a.png"); }
  { const std::string d = Folder(t, "zero"); std::ofstream(d + "/z.png").close(); recon("zero-byte", d, "", "z.png"); }
  { const std::string d = Folder(t, "one"); cv::imwrite(d + "/one.png", Pattern(1, 1)); recon("1x1", d, "", "one.png"); }
  { const std::string d = Folder(t, "huge"); test::WritePngHeaderOnly(d + "/huge.png", 20000, 20000); recon("20000x20000", d, "", "20000x20000"); }
  { const std::string d = Folder(t, "mixed"); cv::imwrite(d + "/a.png", Pattern(64, 48)); cv::imwrite(d + "/b.png", Pattern(80, 48));
    recon("mixed-resolutions-one-camera", d, "--camera single", "--camera"); }
  WriteFileAtomically(t / "broken.mp4", "not a video at all");
  recon("unopenable-video", t / "broken.mp4", "", "broken.mp4");
  recon("conflicting-flags", scene + "/images", "--intrinsics 200,200,160,120 --camera per-image", "--intrinsics");
  WriteFileAtomically(t / "K.txt", "-262.5 262.5 160 120\n");
  recon("negative-focal", scene + "/images", "--intrinsics " + (t / "K.txt"), "K.txt");
  recon("unwritable-output", scene + "/images", "", "/proc/dage-ws");
  cases.back().args = "reconstruct " + scene + "/images -o /proc/dage-ws/ws";
  recon("unknown-core", scene + "/images", "--core magic", "--core");
  recon("dage-core-without-weights", scene + "/images", "--core dage", "--weights");
  { const std::string w = ws("newer-manifest"); fs::create_directories(w);
    WriteFileAtomically(w + "/manifest.json", R"({"manifest_version": 99, "stages": {}})"); recon("newer-manifest", scene + "/images", "", "manifest.json"); }

  // A finished sparse workspace to damage.
  const std::string good = t / "good";
  std::string out;
  ASSERT_EQ(test::RunDage("reconstruct " + scene + "/images -o " + good + " --sparse-only --mesh none --until core", &out), 0) << out;
  {
    const std::string w = t / "nan-ws";
    fs::copy(good, w, fs::copy_options::recursive);
    // NaN into the first coordinate of the sparse points (npy v1: 10-byte preamble + header).
    std::string b = ReadFile(w + "/core/sparse/points.npy");
    const size_t hl = uint8_t(b[8]) | (size_t(uint8_t(b[9])) << 8);
    const bool f64 = b.find("<f8") != std::string::npos;
    if (f64) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      std::memcpy(&b[10 + hl], &nan, 8);
    } else {
      const float nan = std::numeric_limits<float>::quiet_NaN();
      std::memcpy(&b[10 + hl], &nan, 4);
    }
    WriteFileAtomically(w + "/core/sparse/points.npy", b);
    cases.push_back({"nan-in-prediction", "fuse " + w, "points.npy", {w + "/fuse/cloud.ply"}});
  }
  cases.push_back({"gt-with-fewer-frames", "eval " + good + " --gt " + scene + "?frames=0-2", "frames", {good + "/eval/summary.json"}});
  {
    // A COLMAP model whose point track names an image that does not exist.
    const std::string m = Folder(t, "colmap");
    WriteFileAtomically(m + "/cameras.txt", "1 PINHOLE 320 240 262.5 262.5 160 120\n");
    WriteFileAtomically(m + "/images.txt", "1 1 0 0 0 0 0 0 1 00000.png\n10 20 1\n");
    WriteFileAtomically(m + "/points3D.txt", "1 0 0 3 255 255 255 0.1 1 0 7 0\n");
    cases.push_back({"colmap-dangling-track", "eval " + good + " --gt " + m, "points3D", {good + "/eval/summary.json"}});
  }
  if (have_dage) {
    const std::string img = test::SharedDir() + "/datasets/templeSparseRing/templeSR0001.png";
    auto net = [&](const std::string& n, const std::string& w, const std::string& extra, const std::string& needle) {
      const std::string dump = t / (n + ".safetensors");
      cases.push_back({n, "net --config " + cfg + " --section tiny --weights " + w + " --images " + img + " --dump " + dump + " " + extra, needle, {dump}});
    };
    const std::string full = ReadFile(weights);
    WriteFileAtomically(t / "trunc.safetensors", full.substr(0, full.size() - 1000));
    net("checkpoint-truncated", t / "trunc.safetensors", "", "trunc.safetensors");
    // Rewrite the header: rename one key, change one shape, one dtype; poison one value.
    uint64_t n = 0;
    for (int i = 7; i >= 0; --i) n = (n << 8) | uint8_t(full[i]);
    const std::string header = full.substr(8, n), data = full.substr(8 + n);
    auto with_header = [&](const std::string& file, std::string h, const std::string& d) {
      while (h.size() % 8) h.push_back(' ');
      std::string s(8, '\0');
      for (int i = 0; i < 8; ++i) s[i] = char((uint64_t(h.size()) >> (8 * i)) & 0xff);
      WriteFileAtomically(t / file, s + h + d);
      return t / file;
    };
    auto replaced = [&](std::string h, const std::string& a, const std::string& b) {
      const auto p = h.find(a);
      if (p != std::string::npos) h.replace(p, a.size(), b);
      return h;
    };
    net("checkpoint-wrong-key", with_header("key.safetensors", replaced(header, "\"adapter.linear_out.bias\"", "\"adapter.linear_out.bogus\""), data), "",
        "adapter.linear_out");
    {
      nlohmann::json h = nlohmann::json::parse(header);
      h["hr_scale_head.4.bias"]["shape"] = {1, 1};
      net("checkpoint-wrong-shape", with_header("shape.safetensors", h.dump(), data), "", "hr_scale_head.4.bias");
      nlohmann::json g = nlohmann::json::parse(header);
      g["hr_scale_head.4.bias"]["dtype"] = "I32";
      net("checkpoint-wrong-dtype", with_header("dtype.safetensors", g.dump(), data), "", "hr_scale_head.4.bias");
      nlohmann::json k = nlohmann::json::parse(header);
      std::string d = data;
      const uint64_t off = k["encoder.norm.weight"]["data_offsets"][0].get<uint64_t>();
      const float nan = std::numeric_limits<float>::quiet_NaN();
      std::memcpy(&d[off + 4], &nan, 4);
      net("checkpoint-nan", with_header("nan.safetensors", header, d), "", "encoder.norm.weight");
    }
    net("config-does-not-match", weights, "--section full", "tiny-weights.safetensors");
    cases.back().args = "net --config " + cfg + " --section full --weights " + weights + " --images " + img + " --dump " + (t / "cfg.safetensors");
    net("device-cuda-without-cuda", weights, "--device cuda", "--device cuda");
  } else {
    std::fprintf(stderr, "\n*** ../shared/dage is absent: the checkpoint cases of the bad-input suite are NOT run ***\n\n");
  }

  ASSERT_GE(cases.size(), 20u);
  for (const auto& c : cases) {
    std::string o;
    const int rc = test::RunDage(c.args, &o);
    EXPECT_TRUE(rc > 0 && rc < 128) << c.name << ": exit " << rc << " (0 = accepted, >= 128 = crash signal)\n" << o;
    int error_lines = 0;
    std::istringstream ls(o);
    std::string line, error;
    while (std::getline(ls, line))
      if (line.find("error") != std::string::npos) ++error_lines, error = line;
    EXPECT_EQ(error_lines, 1) << c.name << ":\n" << o;
    EXPECT_NE(error.find(c.needle), std::string::npos) << c.name << ": the error should name '" << c.needle << "':\n" << o;
    for (const auto& p : c.must_not_exist) EXPECT_FALSE(fs::exists(p)) << c.name << " left " << p;
  }
  std::printf("[ bad input ] %zu cases\n", cases.size());
}

}  // namespace
