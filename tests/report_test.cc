// `dage eval` end to end: numbers against an independent computation, and the HTML report in
// a real browser (headless Chromium).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "datasets/loaders.h"
#include "base/atomic_file.h"
#include "scene/json_utils.h"
#include "export/prediction_io.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {
// One reconstructed workspace shared by the tests of this file (each runs as its own process
// under ctest): built aside and renamed into place, reused when already there.
const std::string& Workspace() {
  static std::string ws;
  if (ws.empty()) {
    ws = (fs::path(DAGE_TEST_TMP_DIR) / "evalws-v3").string();
    if (!fs::exists(ws + "/eval/summary.json")) {
      const std::string tmp = ws + ".tmp-" + std::to_string(::getpid());
      const std::string scene = test::CachedSceneDir(320, 240, 10);
      std::string out;
      const int rc = test::RunDage("reconstruct " + scene + "/images -o " + tmp + " --mvs-iterations 3 --mesh none --gt " + scene, &out);
      EXPECT_EQ(rc, 0) << out;
      std::error_code ec;
      fs::rename(tmp, ws, ec);
      if (ec) fs::remove_all(tmp, ec);
    }
  }
  return ws;
}
}  // namespace

TEST(EvalCommand, AteAgreesWithAnIndependentComputation) {
  const std::string ws = Workspace();
  const auto summary = ReadJsonFile(ws + "/eval/summary.json");
  const double ate = summary["poses"]["ate_rmse"];
  // Independent: Eigen's own Umeyama on the centres, then the RMSE.
  const Prediction p = ReadPrediction(ws + "/core");
  const GroundTruth gt = LoadGroundTruth(test::CachedSceneDir(320, 240, 10));
  std::vector<int> idx;
  for (size_t i = 0; i < p.frames.size(); ++i)
    if (p.frames[i].registered) idx.push_back(int(i));
  Eigen::Matrix3Xd src(3, idx.size()), dst(3, idx.size());
  for (size_t k = 0; k < idx.size(); ++k) {
    src.col(k) = p.frames[idx[k]].pose.t * p.metric_scale;
    dst.col(k) = gt.poses[gt.Find(p.frames[idx[k]].name)].t;
  }
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
  double sum = 0;
  for (size_t k = 0; k < idx.size(); ++k) sum += ((T * src.col(k).homogeneous()).head<3>() - dst.col(k)).squaredNorm();
  const double ref = std::sqrt(sum / idx.size());
  EXPECT_NEAR(ate, ref, 1e-6 * ref);
  EXPECT_TRUE(summary.contains("depth"));
  EXPECT_TRUE(summary.contains("cloud"));
  EXPECT_TRUE(fs::exists(ws + "/eval/per_frame.csv"));
  EXPECT_TRUE(fs::exists(ws + "/eval/error_cloud.ply"));
}

TEST(EvalCommand, GroundTruthWithFewerFramesIsRefused) {
  const std::string ws = Workspace();
  std::string out;
  const std::string scene = test::CachedSceneDir(320, 240, 10);
  EXPECT_EQ(test::RunDage("eval " + ws + " --gt '" + scene + "?frames=0-4'", &out), 2) << out;
  EXPECT_NE(out.find("fewer than the workspace"), std::string::npos) << out;
}

TEST(EvalReport, RendersInHeadlessChromium) {
  const std::string browser = test::ChromiumBinary();
  if (browser.empty()) {
    std::fprintf(stderr, "\n*** SKIPPED: no chromium installed (run ./setup.sh) ***\n\n");
    GTEST_SKIP() << "chromium absent";
  }
  const std::string ws = Workspace();
  test::TempDir t("chromium");
  // The report plus a probe that records, after load, how many images decoded.
  std::string html = ReadFile(ws + "/eval/report.html");
  const std::string probe =
      "<script>window.addEventListener('load',function(){var im=document.images,ok=0;for(var i=0;i<im.length;i++)"
      "if(im[i].complete&&im[i].naturalWidth>0)ok++;document.body.setAttribute('data-images',im.length+'/'+ok);});</script>";
  html.insert(html.rfind("</body>"), probe);
  WriteFileAtomically(t / "report.html", html);
  // Software WebGL (SwiftShader) for the report's 3D view, opted into as Chromium asks.
  const std::string cmd = browser + " --headless --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader --enable-logging=stderr --v=0"
                          " --virtual-time-budget=5000 --dump-dom file://" +
                          (t / "report.html") + " > " + (t / "dom.html") + " 2> " + (t / "console.log");
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadFile(t / "console.log");
  const std::string dom = ReadFile(t / "dom.html"), console = ReadFile(t / "console.log");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(dom, m, std::regex("data-images=\"(\\d+)/(\\d+)\""))) << dom.substr(0, 500);
  EXPECT_GT(std::stoi(m[1]), 0);
  EXPECT_EQ(m[1], m[2]) << "some images did not decode";
  EXPECT_NE(dom.find("<svg"), std::string::npos);
  // Every console message the page logged, except the GL driver's own performance notes (the
  // 3D view reads its pixels back once, which SwiftShader reports as a stall).
  std::istringstream lines(console);
  std::string line, page_messages;
  while (std::getline(lines, line))
    if (line.find("CONSOLE") != std::string::npos && line.find("GL Driver Message") == std::string::npos) page_messages += line + "\n";
  EXPECT_TRUE(page_messages.empty()) << page_messages;
  EXPECT_EQ(console.find("Uncaught"), std::string::npos) << console;
}
