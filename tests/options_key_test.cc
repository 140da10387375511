// Cache keys are complete: every field of every option section, the program version and the
// contents (not the names) of every external input re-run exactly the stage that owns them and
// the stages after it; nothing else. Checked on a finished workspace by planning (the dry run
// computes the same keys as a real run) and once by a real run.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "base/atomic_file.h"
#include "base/error.h"
#include "pipeline/cli_options.h"
#include "pipeline/pipeline.h"
#include "pipeline/stage_registry.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {

// A small finished workspace with every stage enabled, and files for every path option.
struct Fixture {
  std::string root, ws, images, gt, masks, weights, config;
  PipelineOptions base;
};

const Fixture& Finished() {
  static Fixture f = [] {
    Fixture x;
    x.root = std::string(DAGE_TEST_TMP_DIR) + "/options-key";
    fs::remove_all(x.root);
    fs::create_directories(x.root);
    const std::string scene = test::CachedSceneDir(320, 240, 6);
    x.images = x.root + "/images";
    fs::copy(scene + "/images", x.images);
    x.gt = scene;
    x.masks = x.root + "/masks";
    fs::create_directories(x.masks);
    cv::imwrite(x.masks + "/unused.png", cv::Mat(8, 8, CV_8U, cv::Scalar(255)));
    x.weights = x.root + "/weights.safetensors";
    x.config = x.root + "/config.json";
    WriteFileAtomically(x.weights, "not read by the classical core");
    WriteFileAtomically(x.config, "{}");
    x.ws = x.root + "/ws";
    PipelineOptions& o = x.base;
    o.ingest.input = x.images;
    o.core.classical.mvs.scale = 0.5;
    o.core.dage.weights = x.weights;
    o.core.dage.config = x.config;
    o.refine.enabled = true;
    o.fuse.mask_dir = x.masks;
    o.mesh.method = "grid";
    o.exporter.formats = "colmap-txt";
    o.eval.gt = x.gt;
    RunOptions run;
    run.workspace = x.ws;
    PipelineOptions copy = o;
    RunPipeline(copy, run);
    return x;
  }();
  return f;
}

std::map<std::string, std::string> Plan(PipelineOptions o) {
  RunOptions run;
  run.workspace = Finished().ws;
  run.dry_run = true;
  std::map<std::string, std::string> status;
  for (const auto& s : RunPipeline(o, run)) status[s.stage] = s.status;
  return status;
}

// Stages from `owner` on must re-run (or be skipped, when the change disables the owner);
// earlier ones must not.
void ExpectRerunsFrom(const std::map<std::string, std::string>& plan, const std::string& owner, const std::string& what) {
  const auto names = StageNames();
  bool reached = false;
  for (const auto& n : names) {
    reached |= n == owner;
    const std::string st = plan.at(n);
    if (!reached) EXPECT_EQ(st, "up-to-date") << what << ": stage " << n << " before " << owner;
    else if (n == owner) EXPECT_TRUE(st == "would-run" || st == "skipped") << what << ": owner " << n << " is " << st;
    else EXPECT_TRUE(st == "would-run" || st == "skipped") << what << ": later stage " << n << " is " << st;
  }
}

// Some value other than the current one, of the field's type (and one of its choices).
void Perturb(const OptionField& f, const Fixture& x, bool make_files = true) {
  const auto choices = f.Choices();
  if (!choices.empty()) {
    const std::string cur = *std::get<std::string*>(f.ref);
    for (const auto& c : choices)
      if (c != cur && c != "none") {
        *std::get<std::string*>(f.ref) = c;
        return;
      }
  }
  std::visit(
      [&](auto* p) {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<T, bool>) *p = !*p;
        else if constexpr (std::is_same_v<T, double>) *p = *p * 1.5 + 0.125;
        else if constexpr (std::is_same_v<T, std::string>) {
          if (f.name == "intrinsics") {
            *p = "300,300,159.5,119.5";
          } else if (f.IsPath() && make_files) {
            // Another file or folder with other contents.
            const std::string other = x.root + "/other-" + f.name;
            if (fs::is_directory(*p)) {
              fs::remove_all(other);
              fs::copy(*p, other, fs::copy_options::recursive);
              WriteFileAtomically(other + "/extra.png", "x");
            } else {
              WriteFileAtomically(other, "other contents");
            }
            *p = other;
          } else {
            *p = *p + (p->empty() ? "*.png" : ",x");
          }
        } else {
          *p = *p + 1;
        }
      },
      f.ref);
}

}  // namespace

TEST(StageKeys, EveryOptionFieldRerunsItsStageAndTheLaterOnes) {
  const Fixture& x = Finished();
  ASSERT_EQ(Plan(x.base), (std::map<std::string, std::string>{{"ingest", "up-to-date"}, {"core", "up-to-date"}, {"refine", "up-to-date"},
                                                              {"fuse", "up-to-date"}, {"mesh", "up-to-date"}, {"export", "up-to-date"},
                                                              {"eval", "up-to-date"}}));
  PipelineOptions probe = x.base;
  const auto sections = AllOptionSections(probe);
  size_t fields = 0;
  std::set<std::string> owners;
  for (size_t si = 0; si < sections.size(); ++si)
    for (size_t fi = 0; fi < sections[si].fields.size(); ++fi) {
      PipelineOptions o = x.base;
      const auto secs = AllOptionSections(o);
      const OptionField& f = secs[si].fields[fi];
      Perturb(f, x);
      const std::string what = secs[si].name + "." + f.name;
      ExpectRerunsFrom(Plan(o), secs[si].stage, what);
      ++fields;
      owners.insert(secs[si].stage);
    }
  EXPECT_GT(fields, 100u);
  EXPECT_EQ(owners.size(), StageNames().size()) << "every stage owns options";
}

TEST(StageKeys, ProgramVersionRerunsEveryStage) {
  const Fixture& x = Finished();
  OverrideProgramVersionForTesting("999.0.0-test");
  const auto plan = Plan(x.base);
  OverrideProgramVersionForTesting("");
  ExpectRerunsFrom(plan, "ingest", "program version");
  EXPECT_EQ(Plan(x.base).at("ingest"), "up-to-date");
}

TEST(StageKeys, ContentsNotNamesOfExternalInputs) {
  const Fixture& x = Finished();
  struct Input {
    std::string file, owner;
  };
  // One file inside each external input that the fixture's options name.
  const std::vector<Input> inputs = {{x.images + "/00002.png", "ingest"}, {x.weights, "core"}, {x.config, "core"},
                                     {x.masks + "/unused.png", "fuse"}, {x.gt + "/cameras.json", "eval"}};
  for (const auto& in : inputs) {
    ASSERT_TRUE(fs::exists(in.file)) << in.file;
    const std::string saved = ReadFile(in.file);
    // Same contents, new modification time: nothing re-runs.
    fs::last_write_time(in.file, fs::last_write_time(in.file) + std::chrono::seconds(5));
    ExpectRerunsFrom(Plan(x.base), "none", "touching " + in.file);
    // Other contents (same name): the owner and the later stages re-run.
    WriteFileAtomically(in.file, saved + " ");
    ExpectRerunsFrom(Plan(x.base), in.owner, "changing " + in.file);
    WriteFileAtomically(in.file, saved);
    ExpectRerunsFrom(Plan(x.base), "none", "restoring " + in.file);
  }
  // The same images under another name: still up to date.
  const std::string moved = x.root + "/images-elsewhere";
  fs::remove_all(moved);
  fs::copy(x.images, moved);
  PipelineOptions o = x.base;
  o.ingest.input = moved;
  ExpectRerunsFrom(Plan(o), "none", "the same images elsewhere");
}

TEST(StageKeys, ARealRunRerunsExactlyThePlannedStages) {
  const Fixture& x = Finished();
  PipelineOptions o = x.base;
  o.fuse.voxel_size_rel = 0.004;
  RunOptions run;
  run.workspace = x.ws;
  std::map<std::string, std::string> ran;
  for (const auto& s : RunPipeline(o, run)) ran[s.stage] = s.status;
  EXPECT_EQ(ran["ingest"], "up-to-date");
  EXPECT_EQ(ran["core"], "up-to-date");
  EXPECT_EQ(ran["refine"], "up-to-date");
  EXPECT_EQ(ran["fuse"], "ran");
  EXPECT_EQ(ran["mesh"], "ran");
  EXPECT_EQ(ran["export"], "ran");
  EXPECT_EQ(ran["eval"], "ran");
  // And back: the original options re-run fuse on, and the plan of them is then current.
  PipelineOptions b = x.base;
  RunPipeline(b, run);
  ExpectRerunsFrom(Plan(x.base), "none", "after the real run");
}

TEST(OptionsModel, ConfigFileRoundTripsEveryField) {
  PipelineOptions a;
  const auto sa = AllOptionSections(a);
  for (const auto& sec : sa)
    for (const auto& f : sec.fields) Perturb(f, Fixture{}, /*make_files=*/false);
  const std::string path = std::string(DAGE_TEST_TMP_DIR) + "/options-run.json";
  WriteFileAtomically(path, OptionsToJson(sa).dump(1));
  PipelineOptions b;
  const auto sb = AllOptionSections(b);
  ApplyConfigFile(path, sb);
  EXPECT_EQ(OptionsToJson(sa), OptionsToJson(sb));
  // Unknown names are errors naming the file.
  WriteFileAtomically(path, R"({"Fuse": {"no_such_field": 1}})");
  try {
    ApplyConfigFile(path, sb);
    FAIL() << "unknown field accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("Fuse.no_such_field"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  WriteFileAtomically(path, R"({"Fuse": {"icp": 3}})");
  EXPECT_THROW(ApplyConfigFile(path, sb), Error);
}

TEST(OptionsModel, AliasesRewriteToCanonicalNames) {
  const std::vector<std::string> in = {"dage", "reconstruct", "X", "--mvs-scale", "0.5", "--icp", "--sparse-only", "--every=3", "-o", "W"};
  const auto out = RewriteAliases(in, 2);
  const std::vector<std::string> want = {"dage", "reconstruct", "X", "--PatchMatch.scale", "0.5", "--Fuse.icp=true", "--Classical.dense=false",
                                         "--Ingest.every=3", "-o", "W"};
  EXPECT_EQ(out, want);
  // Every alias names a real option.
  PipelineOptions o;
  std::set<std::string> names;
  for (const auto& sec : AllOptionSections(o))
    for (const auto& f : sec.fields) names.insert(sec.name + "." + f.name);
  for (const auto& a : OptionAliases()) EXPECT_TRUE(names.count(a.canonical)) << a.alias << " -> " << a.canonical;
}
