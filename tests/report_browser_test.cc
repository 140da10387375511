// The HTML report opened in headless Chromium as a user would: no script errors, every plot has
// axis labels and ticks, the 3D view draws, and screenshots are kept under
// build/test-artefacts/ for people to look at.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>

#include "base/atomic_file.h"
#include "datasets/loaders.h"
#include "export/ply_io.h"
#include "stages/eval/eval.h"
#include "test_util.h"

namespace dage {
namespace {
namespace fs = std::filesystem;

std::string ArtefactDir() {
  const std::string d = std::string(DAGE_TEST_TMP_DIR) + "/../test-artefacts";
  fs::create_directories(d);
  return fs::canonical(d).string();
}

// Loads the page headless (software WebGL), returns the DOM after its scripts ran, and writes a
// full-page screenshot.
std::string RenderInChromium(const std::string& html, const std::string& screenshot) {
  const std::string chrome = test::ChromiumBinary();
  if (chrome.empty()) ADD_FAILURE() << "chromium is not installed: setup.sh installs it (Debian package chromium)";
  const std::string flags = " --headless=new --no-sandbox --disable-dev-shm-usage --use-angle=swiftshader --enable-unsafe-swiftshader "
                            "--hide-scrollbars --virtual-time-budget=15000 --user-data-dir=" + fs::path(screenshot).parent_path().string() + "/chrome-profile";
  const std::string dom = screenshot + ".dom.html";
  const std::string url = "file://" + fs::absolute(html).string();
  const std::string cmd1 = "timeout 120 " + chrome + flags + " --dump-dom '" + url + "' > '" + dom + "' 2> '" + dom + ".log'";
  EXPECT_EQ(std::system(cmd1.c_str()), 0) << ReadFile(dom + ".log");
  const std::string cmd2 = "timeout 120 " + chrome + flags + " --window-size=1280,3200 --screenshot='" + screenshot + "' '" + url + "' > /dev/null 2>&1";
  EXPECT_EQ(std::system(cmd2.c_str()), 0);
  return ReadFile(dom);
}

int Attribute(const std::string& dom, const std::string& name) {
  std::smatch m;
  if (!std::regex_search(dom, m, std::regex(name + "=\"(\\d+)\""))) return -1;
  return std::stoi(m[1]);
}

void CheckReport(const std::string& html, const std::string& tag, int min_plots) {
  if (test::ChromiumBinary().empty()) GTEST_FAIL() << "chromium is not installed: run setup.sh (it installs the Debian package chromium)";
  const std::string shot = ArtefactDir() + "/report-" + tag + ".png";
  const std::string dom = RenderInChromium(html, shot);
  ASSERT_FALSE(dom.empty());
  EXPECT_EQ(Attribute(dom, "data-ready"), 1) << "the report's scripts did not finish";
  EXPECT_EQ(Attribute(dom, "data-js-errors"), 0) << "script errors: see #js-errors in " << shot << ".dom.html";
  // Every plot: two axis labels, ticks on both axes.
  const std::regex svg("<svg class=\"plot\"[\\s\\S]*?</svg>");
  int plots = 0;
  for (auto it = std::sregex_iterator(dom.begin(), dom.end(), svg); it != std::sregex_iterator(); ++it, ++plots) {
    const std::string s = it->str();
    size_t labels = 0, ticks = 0;
    for (size_t p = s.find("class=\"axis-label\""); p != std::string::npos; p = s.find("class=\"axis-label\"", p + 1)) ++labels;
    for (size_t p = s.find("class=\"tick\""); p != std::string::npos; p = s.find("class=\"tick\"", p + 1)) ++ticks;
    EXPECT_EQ(labels, 2u) << "plot " << plots << " of " << tag;
    EXPECT_GE(ticks, 4u) << "plot " << plots << " of " << tag;
  }
  EXPECT_GE(plots, min_plots);
  // The 3D view drew something.
  EXPECT_GT(Attribute(dom, "data-drawn-pixels"), 2000) << "the WebGL canvas stayed blank";
  const cv::Mat img = cv::imread(shot);
  ASSERT_FALSE(img.empty()) << "no screenshot at " << shot;
  cv::Scalar mean, sd;
  cv::meanStdDev(img, mean, sd);
  EXPECT_GT(sd[0], 5) << "the screenshot is blank";
  std::fprintf(stderr, "report screenshot: %s\n", shot.c_str());
}

TEST(ReportBrowser, WorkspaceReportWithScanDrawsEverything) {
  const std::string dir = test::CachedSceneDir();
  const SyntheticScene& sc = test::CachedScene();
  const GroundTruth gt = LoadGroundTruth(dir);
  const Prediction pred = test::PredictionFromScene(sc, 0.5, 0.01, 0.01, 4);
  PointCloud fused = sc.surface;
  EvalOptions opt;
  opt.gt = dir;
  opt.gt_scan = dir + "/gt_points.ply";
  opt.units = "m";
  test::TempDir out("report_ws");
  const auto summary = EvaluateAll(sc.images, pred, &fused, gt, opt, out.path());
  ASSERT_TRUE(summary.contains("scan"));
  CheckReport(out / "report.html", "workspace", 6);
  const std::string html = ReadFile(out / "report.html");
  EXPECT_EQ(html.find("http://"), html.find("http://www.w3.org/2000/svg"));  // no external resource but the SVG namespace
  EXPECT_EQ(html.find("https://"), std::string::npos);
}

TEST(ReportBrowser, CloudFileReportDrawsEverything) {
  const std::string dir = test::CachedSceneDir();
  test::TempDir out("report_cloud");
  PointCloud c = test::CachedScene().surface;
  for (size_t i = 0; i < c.size(); i += 3) c.points[i].z() += 0.004f;
  WritePly(out / "cloud.ply", c);
  EvalOptions opt;
  opt.gt_scan = dir + "/gt_points.ply";
  opt.tnt_tau = "0.01,0.005";
  opt.units = "m";
  const auto summary = EvaluateCloudFile(out / "cloud.ply", opt, out / "eval");
  ASSERT_EQ(summary["scan"]["tanks_and_temples"].size(), 2u);
  EXPECT_GT(summary["scan"]["tanks_and_temples"][0]["fscore"].get<double>(), 0.8);
  CheckReport(out / "eval/report.html", "cloud", 3);
}

}  // namespace
}  // namespace dage
