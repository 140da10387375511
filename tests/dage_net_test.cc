// The DAGE network against the official code's golden tensors (shared/dage), its invariants,
// the full-size key list, and strict checkpoint loading.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "base/atomic_file.h"
#include "base/error.h"
#include "base/threads.h"
#include "export/prediction_io.h"
#include "scene/json_utils.h"
#include "stages/core/dage/dage_model.h"
#include "stages/core/dage/focal_shift.h"
#include "stages/core/dage/gemm.h"
#include "export/colmap_model.h"
#include "stages/core/dage/layers.h"
#include "stages/core/dage/net_runner.h"
#include "stages/core/dage/preprocess.h"
#include "stages/core/dage/reusing_allocator.h"
#include "tests/test_util.h"

using namespace dage;
using namespace dage::net;
using namespace dage::test;

namespace {

std::string Golden(const std::string& f) { return SharedDir() + "/dage/" + f; }

at::Tensor ToTensor(const TensorView& v) {
  at::ScalarType t = at::kFloat;
  if (v.dtype == DType::kI64) t = at::kLong;
  if (v.dtype == DType::kU8) t = at::kByte;
  return at::from_blob(const_cast<uint8_t*>(v.data), v.shape, at::TensorOptions().dtype(t)).clone();
}

std::map<std::string, at::Tensor> LoadAll(const std::string& path) {
  auto f = SafetensorsFile::Open(path);
  std::map<std::string, at::Tensor> out;
  for (const auto& [k, v] : f->tensors()) out[k] = ToTensor(v);
  return out;
}

// README tolerances: integer tensors exact; float tensors max|diff| <= 1e-4 * max|ref|; the mask
// exact except where the logit's sigmoid is within 1e-5 of the threshold.
void ExpectMatchesGolden(const std::map<std::string, at::Tensor>& ref, const std::map<std::string, at::Tensor>& got, const std::string& what) {
  int compared = 0;
  for (const auto& [name, r] : ref) {
    if (name.rfind("solver_test.", 0) == 0) continue;  // the solver's own test, below
    auto it = got.find(name);
    ASSERT_NE(it, got.end()) << what << ": missing " << name;
    const at::Tensor& g = it->second;
    ASSERT_EQ(r.sizes(), g.sizes()) << what << ": shape of " << name;
    ++compared;
    if (name == "infer.mask_s4") {
      const at::Tensor near = (at::sigmoid(ref.at("out.conf_logits_s4")) - 0.2).abs() < 1e-5;
      const int64_t wrong = ((r != g) & ~near).sum().item<int64_t>();
      EXPECT_EQ(wrong, 0) << what << ": mask differs away from the threshold";
    } else if (r.scalar_type() != at::kFloat) {
      EXPECT_TRUE(at::equal(r, g)) << what << ": " << name << " differs (integer tensor, must be exact)";
    } else {
      const double maxref = r.abs().max().item<double>();
      const double diff = (r - g).abs().max().item<double>();
      EXPECT_LE(diff, 1e-4 * std::max(maxref, 1e-12)) << what << ": " << name << " max|diff| " << diff << " max|ref| " << maxref;
    }
  }
  EXPECT_GE(compared, 44) << what;
  // The solver's focal and shift, frame by frame, within 1e-3 relative (its ftol).
  for (const char* name : {"infer.focal", "infer.shift"}) {
    const at::Tensor r = ref.at(name).to(at::kDouble), g = got.at(name).to(at::kDouble);
    for (int64_t i = 0; i < r.numel(); ++i) {
      const double a = r[i].item<double>(), b = g[i].item<double>();
      EXPECT_LE(std::fabs(a - b), 1e-3 * std::fabs(a) + 1e-7) << what << ": " << name << "[" << i << "] " << b << " vs official " << a;
    }
  }
}

struct Case {
  std::string file;
  int budget;
};

std::unique_ptr<DageModel> TinyModel() {
  return std::make_unique<DageModel>(LoadNetConfig(Golden("tiny-config.json"), "tiny"), ParamStore::FromCheckpoint(Golden("tiny-weights.safetensors")));
}

std::map<std::string, at::Tensor> RunFromPreprocessed(DageModel& m, const std::map<std::string, at::Tensor>& ref, int hr_tokens) {
  TensorDump d;
  m.Run(ref.at("input.lr_u8"), ref.at("input.hr_u8"), hr_tokens, &d);
  d.Put("input.raw_u8", ref.at("input.raw_u8"));
  d.Put("input.lr_u8", ref.at("input.lr_u8"));
  d.Put("input.hr_u8", ref.at("input.hr_u8"));
  return d.tensors;
}

class GoldenCase : public ::testing::TestWithParam<Case> {};

// From the raw image files: our own decoding, OpenCV resizes and token-budget rule.
TEST_P(GoldenCase, FromRawImagesMatchesOfficialCode) {
  DAGE_REQUIRE_SHARED("dage/" + GetParam().file);
  auto meta = SafetensorsFile::Open(Golden(GetParam().file))->metadata();
  const auto images = nlohmann::json::parse(meta.at("images")).get<std::vector<std::string>>();
  std::vector<cv::Mat> frames;
  for (const auto& rel : images) {
    cv::Mat bgr = cv::imread(SharedDir() + "/" + rel, cv::IMREAD_COLOR);
    cv::Mat rgb;
    ASSERT_FALSE(bgr.empty()) << rel;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    frames.push_back(rgb);
  }
  TempDir tmp("dage-net");
  NetRunOptions opt;
  opt.config = Golden("tiny-config.json");
  opt.section = "tiny";
  opt.weights = Golden("tiny-weights.safetensors");
  opt.hr_tokens = GetParam().budget;
  RunDageNetwork(frames, opt, tmp / "dump.safetensors", images);
  ExpectMatchesGolden(LoadAll(Golden(GetParam().file)), LoadAll(tmp / "dump.safetensors"), "from raw images");
}

// From the saved preprocessed inputs: the network alone.
TEST_P(GoldenCase, FromPreprocessedInputsMatchesOfficialCode) {
  DAGE_REQUIRE_SHARED("dage/" + GetParam().file);
  const auto ref = LoadAll(Golden(GetParam().file));
  const int tokens = std::stoi(SafetensorsFile::Open(Golden(GetParam().file))->metadata().at("hr_num_tokens"));
  auto m = TinyModel();
  ExpectMatchesGolden(ref, RunFromPreprocessed(*m, ref, tokens), "from preprocessed inputs");
}

// Case 3 is portrait (3 Temple frames rotated): the portrait branch of the size rules and of the
// focal/shift solver.
INSTANTIATE_TEST_SUITE_P(Tiny, GoldenCase,
                         ::testing::Values(Case{"tiny-case1.safetensors", 1200}, Case{"tiny-case2.safetensors", 1400},
                                           Case{"tiny-case3.safetensors", 1000}),
                         [](const ::testing::TestParamInfo<Case>& i) { return i.param.file.substr(5, 5); });

TEST(DageNet, StreamSizesFollowTheOfficialRules) {
  StreamSizes s = ComputeStreamSizes(640, 480, 1200);
  EXPECT_EQ(s.lr_width, 252);
  EXPECT_EQ(s.lr_height, 182);
  EXPECT_EQ(s.hr_rows, 30);
  EXPECT_EQ(s.hr_cols, 40);
  s = ComputeStreamSizes(640, 480, 1400);
  EXPECT_EQ(s.hr_rows, 32);
  EXPECT_EQ(s.hr_cols, 43);
  s = ComputeStreamSizes(480, 640, 3600);  // portrait: the height takes the 252 cap
  EXPECT_EQ(s.lr_height, 252);
  EXPECT_EQ(s.lr_width, 182);
  EXPECT_EQ(s.hr_rows, 69);
  EXPECT_EQ(s.hr_cols, 51);
  s = ComputeStreamSizes(100, 60, 3600);  // small images: floor(side/14)*14 caps the LR side
  EXPECT_EQ(s.lr_width, 98);
  EXPECT_EQ(s.lr_height, 56);
  int r = 0, c = 0;
  ModelHrGrid(30 * 40, 560, 420, &r, &c);
  EXPECT_EQ(r, 30);
  EXPECT_EQ(c, 40);
}

TEST(DageNet, FocalShiftSolverMatchesOfficialOnARealPointMap) {
  DAGE_REQUIRE_SHARED("dage/tiny-case2.safetensors");
  const auto ref = LoadAll(Golden("tiny-case2.safetensors"));
  const at::Tensor uv = ref.at("solver_test.uv_lr_masked").contiguous(), xyz = ref.at("solver_test.xyz_lr_masked").contiguous();
  const FocalShift fs = SolveFocalShift(std::vector<float>(uv.data_ptr<float>(), uv.data_ptr<float>() + uv.numel()),
                                        std::vector<float>(xyz.data_ptr<float>(), xyz.data_ptr<float>() + xyz.numel()));
  const double f_ref = ref.at("solver_test.focal").item<double>(), s_ref = ref.at("solver_test.shift").item<double>();
  EXPECT_NEAR(fs.focal, f_ref, 1e-3 * std::fabs(f_ref));
  EXPECT_NEAR(fs.shift, s_ref, 1e-3 * std::fabs(s_ref));
  // And near the truth (585 px over half the 800 px diagonal; z lowered by 0.25 m).
  EXPECT_NEAR(fs.focal, 1.4625, 0.01);
  EXPECT_NEAR(fs.shift, 0.25, 0.01);
}

// The fov_x branch of get_intrinsics: the focal given, only the shift solved. With the true
// focal the shift comes out nearer the truth than the free solve's.
TEST(DageNet, ShiftSolverWithAKnownFocal) {
  DAGE_REQUIRE_SHARED("dage/tiny-case2.safetensors");
  const auto ref = LoadAll(Golden("tiny-case2.safetensors"));
  const at::Tensor uv = ref.at("solver_test.uv_lr_masked").contiguous(), xyz = ref.at("solver_test.xyz_lr_masked").contiguous();
  const std::vector<float> uvv(uv.data_ptr<float>(), uv.data_ptr<float>() + uv.numel());
  const std::vector<float> xyzv(xyz.data_ptr<float>(), xyz.data_ptr<float>() + xyz.numel());
  // 585 px in a 640 x 480 image: relative to half the 800 px diagonal.
  const double focal = RelativeFocal(585, 640, 480);
  EXPECT_NEAR(focal, 1.4625, 1e-12);
  const FocalShift known = SolveShift(uvv, xyzv, float(focal)), free = SolveFocalShift(uvv, xyzv);
  EXPECT_FLOAT_EQ(float(known.focal), float(focal));
  EXPECT_NEAR(known.shift, 0.25, 0.01);
  EXPECT_LE(std::fabs(known.shift - 0.25), std::fabs(free.shift - 0.25) + 1e-4);
  std::printf("[ dage ] solver_test shift: free %.5f (focal %.5f), focal given %.5f; truth 0.25\n", free.shift, free.focal, known.shift);
}

TEST(DageNet, InterpolatedRopeScalesPositionsBeyondTheMaximum) {
  // One head of 8 channels: 2 frequencies per axis; row positions up to 40 (L = 41 > 32).
  Rope2D plain, interp;
  interp.interpolated_max_len = 32;
  const at::Tensor tokens = at::randn({1, 1, 2, 8});
  const at::Tensor pos = at::tensor(std::vector<int64_t>{40, 3, 5, 3}).view({1, 2, 2});
  const at::Tensor a = interp(tokens, pos), b = plain(tokens, pos);
  // Column positions max 3 (< 32): unchanged halves; row halves rotated by 40 * 32/41 instead of 40.
  EXPECT_TRUE(at::allclose(a.slice(-1, 4), b.slice(-1, 4)));
  const double theta = 40.0 * 32.0 / 41.0;  // frequency 0 of the row half: inv_freq = 1
  const float y0 = tokens[0][0][0][0].item<float>(), y2 = tokens[0][0][0][2].item<float>();
  EXPECT_NEAR(a[0][0][0][0].item<float>(), y0 * std::cos(theta) - y2 * std::sin(theta), 1e-4);
  EXPECT_FALSE(at::allclose(a.slice(-1, 0, 4), b.slice(-1, 0, 4)));
}

TEST(DageNet, GoldenCase2ExercisesTheInterpolatedRope) {
  DAGE_REQUIRE_SHARED("dage/tiny-case2.safetensors");
  const auto ref = LoadAll(Golden("tiny-case2.safetensors"));
  const at::Tensor pos = ref.at("adapter.self_pos");
  EXPECT_GT(pos.select(1, 0).max().item<int64_t>() + 1, 32);  // rows L = 33
  EXPECT_GT(pos.select(1, 1).max().item<int64_t>() + 1, 32);  // cols L = 44
}

TEST(DageNet, PermutingFramesPermutesOutputsAndKeepsTheScale) {
  DAGE_REQUIRE_SHARED("dage/tiny-case1.safetensors");
  const auto ref = LoadAll(Golden("tiny-case1.safetensors"));
  auto m = TinyModel();
  const at::Tensor lr = ref.at("input.lr_u8"), hr = ref.at("input.hr_u8");
  const at::Tensor perm = at::tensor(std::vector<int64_t>{2, 0, 1});
  const DageOutputs a = m->Run(lr, hr, 1200);
  const DageOutputs b = m->Run(lr.index_select(0, perm), hr.index_select(0, perm), 1200);
  EXPECT_NEAR(a.metric_scale, b.metric_scale, 1e-5 * a.metric_scale);
  for (int i = 0; i < 3; ++i) {
    const int64_t j = perm[i].item<int64_t>();  // b's frame i is a's frame j
    const double pmax = a.local_points[j].abs().max().item<double>();
    EXPECT_LE((a.local_points[j] - b.local_points[i]).abs().max().item<double>(), 1e-4 * pmax) << "frame " << j;
    EXPECT_TRUE(at::equal(a.mask[j], b.mask[i]) || (a.mask[j] != b.mask[i]).sum().item<int64_t>() < 5);
    // Poses relative to the (permuted) first frame.
    const at::Tensor rel_a = at::matmul(at::inverse(a.poses[perm[0].item<int64_t>()].to(at::kDouble)), a.poses[j].to(at::kDouble));
    const at::Tensor rel_b = at::matmul(at::inverse(b.poses[0].to(at::kDouble)), b.poses[i].to(at::kDouble));
    EXPECT_LE((rel_a - rel_b).abs().max().item<double>(), 1e-4) << "frame " << j;
  }
}

TEST(DageNet, ZeroAdapterProjectionGivesTheHrOnlyPath) {
  DAGE_REQUIRE_SHARED("dage/tiny-case1.safetensors");
  const auto ref = LoadAll(Golden("tiny-case1.safetensors"));
  auto m = TinyModel();
  const at::Tensor lr = ref.at("input.lr_u8").slice(0, 0, 2), hr = ref.at("input.hr_u8").slice(0, 0, 2);
  const DageOutputs fused = m->Run(lr, hr, 1200);
  RunOptions hr_only;
  hr_only.skip_adapter = true;
  const DageOutputs alone = m->Run(lr, hr, 1200, nullptr, {}, nullptr, hr_only);
  m->adapter().ZeroOutputProjection();
  TensorDump d;
  const DageOutputs zeroed = m->Run(lr, hr, 1200, &d);
  EXPECT_EQ(d.tensors.at("adapter.out").abs().max().item<double>(), 0.0);
  EXPECT_TRUE(at::equal(zeroed.local_points, alone.local_points));
  EXPECT_TRUE(at::equal(zeroed.conf_logits, alone.conf_logits));
  EXPECT_DOUBLE_EQ(zeroed.metric_scale, alone.metric_scale);
  // And the adapter matters when it is not zeroed.
  EXPECT_GT((fused.local_points - alone.local_points).abs().max().item<double>(), 1e-3);
}

std::vector<DeclaredParam> ReadKeyList(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<DeclaredParam> out;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string key, shape, dtype, group, used;
    std::getline(s, key, '\t');
    std::getline(s, shape, '\t');
    std::getline(s, dtype, '\t');
    std::getline(s, group, '\t');
    std::getline(s, used, '\t');
    DeclaredParam p{key, {}, used == "yes"};
    std::istringstream ss(shape);
    std::string d;
    while (std::getline(ss, d, 'x')) p.shape.push_back(std::stoll(d));
    out.push_back(p);
  }
  return out;
}

TEST(DageNet, FullSizeModelHasExactlyTheOfficialKeysAndShapes) {
  DAGE_REQUIRE_SHARED("dage/keys-full.tsv");
  const auto official = ReadKeyList(Golden("keys-full.tsv"));
  ASSERT_EQ(official.size(), 1825u);
  DageModel m(LoadNetConfig(Golden("tiny-config.json"), "full"), ParamStore::Meta());
  std::map<std::string, const DeclaredParam*> ours;
  for (const auto& p : m.params().declared()) ours[p.name] = &p;
  EXPECT_EQ(ours.size(), official.size());
  int64_t used_values = 0;
  for (const auto& o : official) {
    auto it = ours.find(o.name);
    if (it == ours.end()) {
      ADD_FAILURE() << "missing key " << o.name;
      continue;
    }
    EXPECT_EQ(it->second->shape, o.shape) << o.name;
    EXPECT_EQ(it->second->used_at_inference, o.used_at_inference) << o.name;
    if (o.used_at_inference) {
      int64_t n = 1;
      for (auto s : o.shape) n *= s;
      used_values += n;
    }
  }
  EXPECT_NEAR(double(used_values), 1285.2e6, 0.1e6);
}

// Writes a copy of the tiny weights with one change.
std::string ModifiedWeights(const TempDir& tmp, const std::string& tag, const std::function<void(std::map<std::string, at::Tensor>&)>& edit) {
  auto all = LoadAll(Golden("tiny-weights.safetensors"));
  edit(all);
  SafetensorsWriter w;
  for (auto& [k, t] : all) {
    const at::Tensor c = t.contiguous();
    const DType d = c.scalar_type() == at::kFloat ? DType::kF32 : c.scalar_type() == at::kDouble ? DType::kF64 : DType::kI64;
    w.Add(k, d, c.sizes().vec(), c.data_ptr(), size_t(c.numel()) * c.element_size());
  }
  const std::string path = tmp / (tag + ".safetensors");
  w.Write(path);
  return path;
}

void ExpectLoadFails(const std::string& weights, const std::string& section, const std::string& needle) {
  try {
    DageModel m(LoadNetConfig(Golden("tiny-config.json"), section), ParamStore::FromCheckpoint(weights));
    ADD_FAILURE() << "loading " << weights << " did not fail";
  } catch (const dage::Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(DageNet, StrictCheckpointLoadingNamesTheProblem) {
  DAGE_REQUIRE_SHARED("dage/tiny-weights.safetensors");
  TempDir tmp("dage-ckpt");
  ExpectLoadFails(ModifiedWeights(tmp, "missing", [](auto& m) { m.erase("adapter.linear_out.bias"); }), "tiny", "lacks key 'adapter.linear_out.bias'");
  ExpectLoadFails(ModifiedWeights(tmp, "extra", [](auto& m) { m["decoder.99.norm1.weight"] = at::ones({32}); }), "tiny", "unexpected key 'decoder.99.norm1.weight'");
  ExpectLoadFails(ModifiedWeights(tmp, "shape", [](auto& m) { m["hr_neck.input_blocks.0.bias"] = at::ones({33}); }), "tiny", "'hr_neck.input_blocks.0.bias' has shape 33");
  ExpectLoadFails(ModifiedWeights(tmp, "dtype", [](auto& m) { m["camera_head.fc_t.bias"] = m["camera_head.fc_t.bias"].to(at::kDouble); }), "tiny", "is F64");
  ExpectLoadFails(ModifiedWeights(tmp, "nan", [](auto& m) { m["encoder.norm.weight"][3] = NAN; }), "tiny", "'encoder.norm.weight' holds NaN");
  ExpectLoadFails(Golden("tiny-weights.safetensors"), "full", "has shape");  // config does not match the checkpoint
  // Truncated: the header promises more data than the file holds.
  const std::string full = ReadFile(Golden("tiny-weights.safetensors"));
  std::ofstream(tmp / "trunc.safetensors", std::ios::binary).write(full.data(), std::streamsize(full.size() / 2));
  ExpectLoadFails(tmp / "trunc.safetensors", "tiny", "lies outside the file");
  std::ofstream(tmp / "tiny.safetensors", std::ios::binary).write(full.data(), 5);
  ExpectLoadFails(tmp / "tiny.safetensors", "tiny", "too short");
}

TEST(DageNet, CommandLineRejectsATruncatedCheckpointWithOneLine) {
  DAGE_REQUIRE_SHARED("dage/tiny-weights.safetensors");
  TempDir tmp("dage-cli");
  const std::string full = ReadFile(Golden("tiny-weights.safetensors"));
  std::ofstream(tmp / "trunc.safetensors", std::ios::binary).write(full.data(), std::streamsize(full.size() - 100));
  std::string out;
  const int rc = RunDage("net --config " + Golden("tiny-config.json") + " --section tiny --weights " + (tmp / "trunc.safetensors") +
                             " --images " + SharedDir() + "/datasets/templeSparseRing/templeSR0001.png --dump " + (tmp / "d.safetensors"),
                         &out);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("trunc.safetensors"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "d.safetensors"));
}

}  // namespace

namespace {

// The DAGE core inside the pipeline: the workspace prediction holds exactly the network's
// metric pointmaps (masked), poses and pixel intrinsics at the HR image size.
TEST(DageCore, ReconstructWritesTheNetworkOutputAsThePrediction) {
  DAGE_REQUIRE_SHARED("dage/tiny-weights.safetensors");
  DAGE_REQUIRE_SHARED("datasets/templeSparseRing");
  TempDir tmp("dage-core");
  const std::string ds = SharedDir() + "/datasets/templeSparseRing";
  std::string out;
  const int rc = RunDage("reconstruct " + ds + " -o " + (tmp / "ws") + " --max-frames 3 --core dage --config " + Golden("tiny-config.json") +
                             " --section tiny --weights " + Golden("tiny-weights.safetensors") + " --hr-tokens 300 --mesh none --format ply",
                         &out);
  ASSERT_EQ(rc, 0) << out;
  const Prediction pred = ReadPrediction(tmp / "ws/core");
  ASSERT_EQ(pred.frames.size(), 3u);
  EXPECT_TRUE(pred.scale_is_metric);
  EXPECT_EQ(pred.core, "dage");

  std::vector<cv::Mat> frames;
  for (const auto& f : pred.frames) {
    cv::Mat bgr = cv::imread(ds + "/" + f.name, cv::IMREAD_COLOR), rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    frames.push_back(rgb);
  }
  NetRunOptions opt;
  opt.config = Golden("tiny-config.json");
  opt.section = "tiny";
  opt.weights = Golden("tiny-weights.safetensors");
  opt.hr_tokens = 300;
  const NetRunResult r = RunDageNetwork(frames, opt);
  for (size_t i = 0; i < 3; ++i) {
    const FramePrediction& f = pred.frames[i];
    ASSERT_EQ(f.points.cols, 280);
    ASSERT_EQ(f.points.rows, 210);
    EXPECT_NEAR(f.intrinsics.fx, r.frames[i].fx, 1e-6 * std::fabs(r.frames[i].fx));
    EXPECT_NEAR(f.pose.t.x(), r.frames[i].pose[3], 1e-9);
    int valid = 0, mismatched = 0;
    for (int y = 0; y < 210; ++y)
      for (int x = 0; x < 280; ++x) {
        const bool m = r.frames[i].mask.at<uint8_t>(y, x) != 0;
        const cv::Vec3f p = f.points.at<cv::Vec3f>(y, x), q = r.frames[i].points.at<cv::Vec3f>(y, x);
        if (m) {
          ++valid;
          mismatched += cv::norm(p - q) > 1e-6 * (1 + cv::norm(q));
          mismatched += !(f.confidence.at<float>(y, x) > 0.2f);
        } else {
          mismatched += !std::isnan(p[0]) || f.confidence.at<float>(y, x) != 0;
        }
      }
    EXPECT_GT(valid, 0);
    EXPECT_EQ(mismatched, 0) << "frame " << i;
  }
}

// --intrinsics with the DAGE core: the focal goes to the shift-only recovery and the prediction
// (and so every export) carries the given intrinsics at the pointmap's size.
TEST(DageCore, KnownIntrinsicsAreCarriedByThePrediction) {
  DAGE_REQUIRE_SHARED("dage/tiny-weights.safetensors");
  DAGE_REQUIRE_SHARED("datasets/templeSparseRing");
  TempDir tmp("dage-core-k");
  const std::string ds = SharedDir() + "/datasets/templeSparseRing";
  std::string out;
  const int rc = RunDage("reconstruct " + ds + " -o " + (tmp / "ws") + " --max-frames 3 --core dage --config " + Golden("tiny-config.json") +
                             " --section tiny --weights " + Golden("tiny-weights.safetensors") +
                             " --hr-tokens 300 --mesh none --format colmap-txt --intrinsics 1520.4,1525.9,302.3,246.9"
                             // random weights: pointmaps that no real camera sees; keep every point
                             " --min-views 0",
                         &out);
  ASSERT_EQ(rc, 0) << out;
  const Prediction pred = ReadPrediction(tmp / "ws/core");
  for (const auto& f : pred.frames) {
    ASSERT_EQ(f.points.cols, 280);
    const double s = 280.0 / 640.0;
    EXPECT_NEAR(f.intrinsics.fx, 1520.4 * s, 1e-9);
    EXPECT_NEAR(f.intrinsics.fy, 1525.9 * 210.0 / 480.0, 1e-9);
    EXPECT_NEAR(f.intrinsics.cx, (302.3 + 0.5) * s - 0.5, 1e-9);
  }
  const ColmapModel m = ReadColmapText(tmp / "ws/export/sparse_txt/0");
  ASSERT_FALSE(m.cameras.empty());
  const ColmapPinhole k = ColmapPinholeOf(m.cameras.begin()->second);
  EXPECT_NEAR(k.fx, 1520.4, 1e-6);
  EXPECT_NEAR(k.fy, 1525.9, 1e-6);
}

TEST(DageCore, MissingWeightsIsAClearError) {
  DAGE_REQUIRE_SHARED("datasets/templeSparseRing");
  TempDir tmp("dage-core-err");
  std::string out;
  const int rc = RunDage("reconstruct " + SharedDir() + "/datasets/templeSparseRing -o " + (tmp / "ws") + " --max-frames 2 --core dage --mesh none", &out);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("--weights"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "ws/core/prediction.json"));
}

}  // namespace

namespace {

// Any configuration in the schema builds and runs, not only the two given: different widths,
// head counts, depths (odd decoder), no LR registers, other taps, neck levels and resamplers,
// self-attention first in the adapter; on portrait frames.
TEST(DageNet, AnyConfigurationInTheSchemaBuildsAndRunsOnPortraitFrames) {
  DAGE_REQUIRE_SHARED("dage/tiny-config.json");
  nlohmann::json root = nlohmann::json::parse(ReadFile(Golden("tiny-config.json")));
  nlohmann::json c = root["tiny"];
  auto& lr = c["lr_encoder"];
  lr["embed_dim"] = 48, lr["num_heads"] = 3, lr["depth"] = 2, lr["num_register_tokens"] = 0;
  auto& d = c["decoder"];
  d["embed_dim"] = 48, d["num_heads"] = 3, d["depth"] = 3, d["num_register_tokens"] = 2;
  auto& cd = c["camera_decoder"];
  cd["in_dim"] = 96, cd["embed_dim"] = 32, cd["num_heads"] = 2, cd["depth"] = 1, cd["out_dim"] = 8;
  c["camera_head"]["dim"] = 8, c["camera_head"]["res_conv_blocks"] = 1;
  c["point_decoder"]["in_dim"] = 96;
  c["token_splitter"]["dim"] = 48;
  auto& hr = c["hr_encoder"];
  hr["embed_dim"] = 32, hr["num_heads"] = 2, hr["depth"] = 3, hr["taps"] = {0, 2}, hr["dim_out"] = 24;
  auto& a = c["adapter"];
  a["hidden_in_dim"] = 24, a["context_in_dim"] = 96, a["embed_dim"] = 32, a["num_heads"] = 2, a["depth"] = 1, a["out_dim"] = 24,
  a["cross_first"] = false;
  c["hr_neck"] = {{"dim_in", {26, 2, 2, 2}}, {"dim_res_blocks", {24, 16, 8, 8}}, {"num_res_blocks", {1, 0, 1, 0}},
                  {"dim_out", {nullptr, nullptr, nullptr, nullptr}}, {"resamplers", {"conv_transpose", "bilinear", "conv_transpose"}}};
  for (const char* h : {"hr_points_head", "hr_mask_head"})
    c[h] = {{"dim_in", {24, 16, 8, 8}}, {"dim_res_blocks", {24, 16, 8, 8}}, {"num_res_blocks", {0, 1, 0, 1}},
            {"dim_out", {nullptr, nullptr, nullptr, std::string(h) == "hr_points_head" ? 3 : 1}},
            {"resamplers", {"conv_transpose", "bilinear", "conv_transpose"}}};
  auto& cl = c["cls_decoder"];
  cl["in_dim"] = 32, cl["context_dim"] = 24, cl["embed_dim"] = 16, cl["num_heads"] = 1, cl["depth"] = 2, cl["out_dim"] = 32;
  c["hr_scale_head"]["dims"] = {32, 16, 1};
  TempDir tmp("dage-cfg");
  WriteFileAtomically(tmp / "cfg.json", nlohmann::json({{"schema", "dage-golden-config/1"}, {"other", c}}).dump());

  DageModel m(LoadNetConfig(tmp / "cfg.json", "other"), ParamStore::Random(5));
  // Two portrait 300x420 frames: the LR height takes the cap, the HR grid is taller than wide.
  const StreamSizes sz = ComputeStreamSizes(300, 420, 500);
  EXPECT_GT(sz.lr_height, sz.lr_width);
  EXPECT_GT(sz.hr_rows, sz.hr_cols);
  const at::Tensor lr_u8 = at::randint(0, 256, {2, sz.lr_height, sz.lr_width, 3}, at::kByte);
  const at::Tensor hr_u8 = at::randint(0, 256, {2, sz.hr_height(), sz.hr_width(), 3}, at::kByte);
  TensorDump dump;
  const DageOutputs out = m.Run(lr_u8, hr_u8, sz.hr_rows * sz.hr_cols, &dump);
  EXPECT_EQ(out.local_points.sizes(), (std::vector<int64_t>{2, sz.hr_height(), sz.hr_width(), 3}));
  EXPECT_TRUE(at::isfinite(out.local_points).all().item<bool>());
  EXPECT_TRUE(at::isfinite(out.poses).all().item<bool>());
  EXPECT_TRUE(std::isfinite(out.metric_scale) && out.metric_scale > 0);
  EXPECT_EQ(dump.tensors.at("lr.decoder_concat").size(2), 96);
  EXPECT_EQ(dump.tensors.at("hr.features").size(1), 24);
  EXPECT_EQ(dump.tensors.count("neck.level3_f0_s8"), 1u);
  // The rotation part of every pose is a rotation.
  const at::Tensor R = out.poses.slice(1, 0, 3).slice(2, 0, 3).to(at::kDouble);
  EXPECT_LE((at::matmul(R, R.transpose(1, 2)) - at::eye(3, at::kDouble)).abs().max().item<double>(), 1e-5);
}

}  // namespace

// tools/convert_checkpoint.py on a checkpoint written by torch.save (Debian's python3-torch):
// float16 tensors nested under ema_model with a DataParallel "module." prefix. The converted
// file holds every tensor, in float32, equal to the float16 values, and `dage net` runs on it.
TEST(Converter, ConvertsACheckpointWrittenByTorch) {
  DAGE_REQUIRE_SHARED("dage/tiny-weights.safetensors");
  DAGE_REQUIRE_SHARED("dage/tiny-case1.safetensors");
  // Debian's python3 with python3-torch (./setup.sh installs it), whatever python3 PATH finds first.
  ASSERT_EQ(std::system("/usr/bin/python3 -c 'import torch' 2>/dev/null"), 0) << "python3-torch is missing: ./setup.sh installs it";
  TempDir tmp("converter");
  const std::string src = DAGE_TEST_SOURCE_DIR;
  const std::string ckpt = tmp / "dage.pt", out = tmp / "dage.safetensors";
  ASSERT_EQ(std::system(("/usr/bin/python3 " + src + "/tests/tools/make_torch_checkpoint.py " + Golden("tiny-weights.safetensors") + " " + ckpt +
                         " > /dev/null").c_str()),
            0);
  // The official key count is enforced unless asked otherwise.
  EXPECT_NE(std::system(("/usr/bin/python3 " + src + "/tools/convert_checkpoint.py " + ckpt + " " + out + " > /dev/null 2>&1").c_str()), 0);
  ASSERT_EQ(std::system(("/usr/bin/python3 " + src + "/tools/convert_checkpoint.py --allow-key-count-mismatch " + ckpt + " " + out + " > /dev/null").c_str()),
            0);
  const auto original = LoadAll(Golden("tiny-weights.safetensors")), converted = LoadAll(out);
  ASSERT_EQ(converted.size(), original.size());
  for (const auto& [name, t] : original) {
    ASSERT_TRUE(converted.count(name)) << name;
    EXPECT_TRUE(at::equal(converted.at(name), t.to(at::kHalf).to(at::kFloat))) << name;
  }
  auto meta = SafetensorsFile::Open(Golden("tiny-case1.safetensors"))->metadata();
  const auto images = nlohmann::json::parse(meta.at("images")).get<std::vector<std::string>>();
  std::string cmd = "net --config " + Golden("tiny-config.json") + " --section tiny --weights " + out + " --hr-tokens 1200 --dump " +
                    (tmp / "dump.safetensors") + " --images";
  for (const auto& rel : images) cmd += " " + SharedDir() + "/" + rel;
  std::string log;
  ASSERT_EQ(RunDage(cmd, &log), 0) << log;
  const auto dump = LoadAll(tmp / "dump.safetensors");
  EXPECT_TRUE(at::isfinite(dump.at("out.local_points_s4")).all().item<bool>());
}

// The allocator `dage` installs around the network: a freed large block is handed out again
// (no fresh pages), small ones go to libtorch's own allocator, and results are unchanged (the
// golden cases run through RunDageNetwork, which installs it).
TEST(DageNet, ReusingAllocatorHandsFreedBlocksOutAgain) {
  ScopedReusingAllocator scope;
  const auto s0 = ScopedReusingAllocator::Stats();
  void* first = nullptr;
  {
    at::Tensor a = at::empty({4 << 20}, at::kFloat);  // 16 MiB
    first = a.data_ptr();
    a.fill_(1.f);
  }
  at::Tensor b = at::empty({4 << 20}, at::kFloat);
  EXPECT_EQ(b.data_ptr(), first);
  const auto s1 = ScopedReusingAllocator::Stats();
  EXPECT_EQ(s1.hits - s0.hits, 1u);
  at::Tensor small = at::ones({16}, at::kFloat);  // below the cached size: not counted
  EXPECT_EQ(ScopedReusingAllocator::Stats().misses, s1.misses);
  EXPECT_EQ(small.sum().item<float>(), 16.f);
}

// The DAGE core in chunks (metric: joined by SE(3)) through every stage, tiny golden weights.
TEST(DageCore, AChunkedRunFillsTheOutputContractThroughEveryStage) {
  DAGE_REQUIRE_SHARED("dage/tiny-weights.safetensors");
  DAGE_REQUIRE_SHARED("datasets/templeSparseRing");
  TempDir tmp("dage-chunked");
  const std::string ds = SharedDir() + "/datasets/templeSparseRing";
  std::string out;
  const int rc = RunDage("reconstruct " + ds + " -o " + (tmp / "ws") + " --max-frames 8 --core dage --config " + Golden("tiny-config.json") +
                             " --section tiny --weights " + Golden("tiny-weights.safetensors") + " --hr-tokens 300 --chunk 4 --overlap 2 --format ply --gt " + ds,
                         &out);
  ASSERT_EQ(rc, 0) << out;
  const Prediction pred = ReadPrediction(tmp / "ws/core");
  ASSERT_EQ(pred.frames.size(), 8u);
  EXPECT_TRUE(pred.scale_is_metric);
  for (const auto& f : pred.frames) {
    EXPECT_TRUE(f.registered);
    EXPECT_EQ(f.points.cols, 280);
    EXPECT_TRUE(f.pose.R.allFinite() && f.pose.t.allFinite());
  }
  const auto rep = ReadJsonFile(tmp / "ws/core/report.json");
  EXPECT_EQ(rep["chunk_graph"]["alignment"], "SE(3)");
  EXPECT_EQ(rep["chunk_graph"]["chunks"].size(), 3u);
  EXPECT_TRUE(std::filesystem::exists(tmp / "ws/fuse/cloud.ply"));
  EXPECT_TRUE(std::filesystem::exists(tmp / "ws/mesh/mesh.ply"));
  const auto summary = ReadJsonFile(tmp / "ws/eval/summary.json");
  EXPECT_EQ(summary["poses"]["registered"].get<int>(), 8);
}

// The oneDNN products (gemm.h) against libtorch's on the shapes and layouts the network hands
// them: batched inputs, no bias, a permuted view of a fused qkv projection, more keys than
// queries, and an empty batch.
TEST(DageNet, OneDnnProductsEqualLibtorchs) {
  ASSERT_EQ(CurrentGemmBackend(), GemmBackend::kOneDnn) << "the network's default backend";
  at::manual_seed(7);
  const at::Tensor x = at::randn({2, 37, 96}), w = at::randn({160, 96}), b = at::randn({160});
  const at::Tensor ref = at::linear(x, w, b);
  EXPECT_LT((LinearProduct(x, w, b) - ref).abs().max().item<float>(), 1e-4f * ref.abs().max().item<float>());
  EXPECT_TRUE(LinearProduct(x, w, {}).allclose(at::linear(x, w), 1e-4, 1e-4));
  EXPECT_EQ(LinearProduct(at::randn({0, 96}), w, b).sizes(), (std::vector<int64_t>{0, 160}));

  const int64_t B = 2, N = 45, M = 70, H = 4, D = 16;
  const at::Tensor qkv = at::randn({B, N, 3, H, D}).permute({2, 0, 3, 1, 4});  // last dimension dense, rows strided
  const at::Tensor q = qkv[0], k_self = qkv[1], v_self = qkv[2];
  const at::Tensor k = at::randn({B, H, M, D}), v = at::randn({B, H, M, D});
  const double scale = 1.0 / std::sqrt(double(D));
  auto reference = [&](const at::Tensor& qq, const at::Tensor& kk, const at::Tensor& vv) {
    return at::matmul(at::softmax(at::matmul(qq, kk.transpose(-2, -1)) * scale, -1), vv).transpose(1, 2).reshape({B, qq.size(2), H * D});
  };
  const int64_t whole = int64_t(1) << 30, seven_rows = 7 * M * int64_t(sizeof(float));
  EXPECT_TRUE(HeadsAttention(q, k_self, v_self, scale, whole).allclose(reference(q, k_self, v_self), 1e-4, 1e-5));
  EXPECT_TRUE(HeadsAttention(q, k, v, scale, whole).allclose(reference(q, k, v), 1e-4, 1e-5));
  // Blocks of 7 query rows (the last one shorter) give the same as the whole head.
  EXPECT_TRUE(HeadsAttention(q, k, v, scale, seven_rows).allclose(reference(q, k, v), 1e-4, 1e-5));
  // The libtorch path of the layer (chunked scores) gives the same as the oneDNN one.
  SetGemmBackend(GemmBackend::kLibtorch);
  SetAttentionScoreBudget(1 << 20);
  const at::Tensor chunked = MultiHeadAttention(q, at::cat({k, k}, 2), at::cat({v, v}, 2));
  SetAttentionScoreBudget(int64_t(256) << 20);
  SetGemmBackend(GemmBackend::kOneDnn);
  EXPECT_TRUE(MultiHeadAttention(q, at::cat({k, k}, 2), at::cat({v, v}, 2)).allclose(chunked, 1e-4, 1e-5));
}

// The network runs on every CPU of the process by default, not on libtorch's own guess (which is
// one thread on CPUs its detection does not know).
TEST(DageNet, RunsOnEveryUsableCpuByDefault) {
  DAGE_REQUIRE_SHARED("dage/tiny-weights.safetensors");
  at::set_num_threads(1);
  NetRunOptions opt;
  opt.config = Golden("tiny-config.json");
  opt.section = "tiny";
  opt.weights = Golden("tiny-weights.safetensors");
  opt.hr_tokens = 100;
  ASSERT_EQ(opt.threads, 0);
  RunDageNetwork({cv::Mat(120, 160, CV_8UC3, cv::Scalar(90, 120, 150)), cv::Mat(120, 160, CV_8UC3, cv::Scalar(40, 200, 10))}, opt);
  EXPECT_EQ(at::get_num_threads(), UsableCpuCount());
  opt.threads = 1;
  RunDageNetwork({cv::Mat(120, 160, CV_8UC3, cv::Scalar(90, 120, 150)), cv::Mat(120, 160, CV_8UC3, cv::Scalar(40, 200, 10))}, opt);
  EXPECT_EQ(at::get_num_threads(), 1);
}
