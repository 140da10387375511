// Ingest of every input kind and of every bad input.
#include <gtest/gtest.h>

#include <exiv2/exiv2.hpp>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "base/atomic_file.h"
#include "base/error.h"
#include "stages/ingest/ingest.h"
#include "tests/test_util.h"

using namespace dage;
namespace fs = std::filesystem;

namespace {
cv::Mat Pattern(int w, int h, int type = CV_8UC3) {
  cv::Mat m(h, w, type);
  cv::randu(m, 0, type == CV_16UC3 || type == CV_16UC1 ? 65535 : 255);
  return m;
}

std::string IngestError(const std::string& input, IngestOptions opt = {}) {
  test::TempDir out("ingest-out");
  try {
    RunIngest(input, out / "frames", opt);
  } catch (const Error& e) {
    EXPECT_FALSE(fs::exists(out / "frames/frames.json")) << "a failed ingest left a complete-looking frames.json";
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Ingest, EveryImageKind) {
  test::TempDir in("ingest-in"), out("ingest-out");
  cv::imwrite(in / "a_rgb.jpg", Pattern(64, 48));
  cv::imwrite(in / "b_rgb.png", Pattern(64, 48));
  cv::imwrite(in / "c_16bit.png", Pattern(64, 48, CV_16UC3));
  cv::imwrite(in / "d_grey.png", Pattern(64, 48, CV_8UC1));
  cv::imwrite(in / "e_rgba.png", Pattern(64, 48, CV_8UC4));
  cv::imwrite(in / "f_rgb.tiff", Pattern(64, 48));
  cv::imwrite(in / "g_16bit.tif", Pattern(64, 48, CV_16UC1));
  // Formats OpenCV reads that exiv2 does not parse: the size comes from OpenCV.
  cv::imwrite(in / "h_rgb.ppm", Pattern(64, 48));
  cv::imwrite(in / "i_grey.pgm", Pattern(64, 48, CV_8UC1));
  cv::imwrite(in / "j_rgb.bmp", Pattern(64, 48));
  std::ofstream(in / "notes.txt") << "not an image; ignored";
  const IngestReport rep = RunIngest(in.path(), out / "frames", {});
  EXPECT_EQ(rep.frames, 10);
  EXPECT_EQ(rep.ignored, std::vector<std::string>{"notes.txt"});  // named, so the user is told
  const auto frames = LoadFrames(out / "frames");
  ASSERT_EQ(frames.size(), 10u);
  EXPECT_EQ(frames[0].name, "a_rgb.jpg");  // sorted by name
  for (const auto& f : frames) {
    EXPECT_EQ(f.image.type(), CV_8UC3) << f.name;
    EXPECT_EQ(f.width, 64) << f.name;
  }
}

TEST(Ingest, ExifOrientationAndFocal) {
  test::TempDir in("ingest-in"), out("ingest-out");
  const std::string p = in / "photo.jpg";
  cv::imwrite(p, Pattern(80, 40));
  {
    auto img = Exiv2::ImageFactory::open(p);
    img->readMetadata();
    Exiv2::ExifData& exif = img->exifData();
    exif["Exif.Image.Orientation"] = uint16_t(6);  // rotate 90 degrees clockwise to view
    exif["Exif.Photo.FocalLength"] = Exiv2::Rational(35, 10);
    exif["Exif.Photo.FocalLengthIn35mmFilm"] = uint16_t(28);
    img->setExifData(exif);
    img->writeMetadata();
  }
  RunIngest(in.path(), out / "frames", {});
  const auto frames = LoadFrames(out / "frames");
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].width, 40);
  EXPECT_EQ(frames[0].height, 80);
  EXPECT_EQ(frames[0].image.cols, 40);
  ASSERT_TRUE(frames[0].focal_mm.has_value());
  EXPECT_NEAR(*frames[0].focal_mm, 3.5, 1e-9);
  EXPECT_NEAR(frames[0].ExifFocalPixels(), 28.0 / 36.0 * 80, 1e-9);
}

// EXIF make and model part the cameras (two phones' photos of one size get two cameras), and
// without a 35 mm equivalent the focal in pixels comes from the sensor's resolution.
TEST(Ingest, ExifCameraAndSensorResolution) {
  test::TempDir in("ingest-in"), out("ingest-out");
  const char* models[] = {"PhoneA", "PhoneB", "PhoneA"};
  for (int i = 0; i < 3; ++i) {
    const std::string p = in / ("p" + std::to_string(i) + ".jpg");
    cv::imwrite(p, Pattern(80, 60));
    auto img = Exiv2::ImageFactory::open(p);
    img->readMetadata();
    Exiv2::ExifData& exif = img->exifData();
    exif["Exif.Image.Make"] = "Maker";
    exif["Exif.Image.Model"] = models[i];
    exif["Exif.Photo.FocalLength"] = Exiv2::Rational(4, 1);
    exif["Exif.Photo.FocalPlaneXResolution"] = Exiv2::Rational(200, 1);  // pixels per cm
    exif["Exif.Photo.FocalPlaneResolutionUnit"] = uint16_t(3);
    img->setExifData(exif);
    img->writeMetadata();
  }
  RunIngest(in.path(), out / "frames", {});
  const auto frames = LoadFrames(out / "frames", false);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].exif_camera, "Maker PhoneA");
  EXPECT_NE(frames[0].camera_id, frames[1].camera_id);
  EXPECT_EQ(frames[0].camera_id, frames[2].camera_id);
  EXPECT_NEAR(frames[0].ExifFocalPixels(), 4.0 * 20.0, 1e-9);  // 4 mm at 20 pixels per mm
}

TEST(Ingest, VideoWithFrameSampling) {
  test::TempDir in("ingest-in"), out("ingest-out");
  const std::string v = in / "clip.avi";
  cv::VideoWriter w(v, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, cv::Size(64, 48));
  ASSERT_TRUE(w.isOpened()) << "OpenCV has no video writer backend";
  for (int i = 0; i < 10; ++i) w.write(Pattern(64, 48));
  w.release();
  IngestOptions o;
  o.every = 3;
  const IngestReport rep = RunIngest(v, out / "frames", o);
  EXPECT_EQ(rep.frames, 4);  // frames 0, 3, 6, 9
  const auto frames = LoadFrames(out / "frames");
  EXPECT_EQ(frames[1].name, "clip_000003");
  o.max_frames = 2;
  test::TempDir out2("ingest-out");
  EXPECT_EQ(RunIngest(v, out2 / "frames", o).frames, 2);
}

TEST(Ingest, BadInputsNameTheFile) {
  test::TempDir in("ingest-in");
  fs::create_directories(in / "empty");
  EXPECT_NE(IngestError(in / "empty").find("empty folder"), std::string::npos);
  fs::create_directories(in / "text");
  std::ofstream(in / "text/a.txt") << "x";
  EXPECT_NE(IngestError(in / "text").find("no image files"), std::string::npos);
  EXPECT_NE(IngestError(in / "missing").find("does not exist"), std::string::npos);

  auto single = [&](const std::string& dir, const std::string& name, const std::function<void(const std::string&)>& make) {
    fs::create_directories(in / dir);
    make(in / (dir + "/" + name));
    return IngestError(in / dir);
  };
  std::string e = single("trunc_jpg", "t.jpg", [](const std::string& p) {
    cv::imwrite(p, Pattern(64, 48));
    std::string b = ReadFile(p);
    WriteFileAtomically(p, b.substr(0, b.size() / 2));
  });
  EXPECT_NE(e.find("t.jpg"), std::string::npos) << e;
  e = single("trunc_png", "t.png", [](const std::string& p) {
    cv::imwrite(p, Pattern(64, 48));
    std::string b = ReadFile(p);
    WriteFileAtomically(p, b.substr(0, b.size() / 2));
  });
  EXPECT_NE(e.find("t.png"), std::string::npos) << e;
  e = single("zero", "z.png", [](const std::string& p) { std::ofstream(p).close(); });
  EXPECT_NE(e.find("zero-byte"), std::string::npos) << e;
  e = single("tiny", "one.png", [](const std::string& p) { cv::imwrite(p, Pattern(1, 1)); });
  EXPECT_NE(e.find("one.png: is only 1x1"), std::string::npos) << e;
  e = single("huge", "huge.png", [](const std::string& p) { test::WritePngHeaderOnly(p, 20000, 20000); });
  EXPECT_NE(e.find("20000x20000"), std::string::npos) << e;
  e = single("garbage", "noise.jpg", [](const std::string& p) { WriteFileAtomically(p, std::string(5000, '\x42')); });
  EXPECT_NE(e.find("noise.jpg"), std::string::npos) << e;
  e = IngestError(in / "nonvideo.mp4");
  EXPECT_NE(e.find("does not exist"), std::string::npos) << e;
  WriteFileAtomically(in / "broken.mp4", "not a video at all");
  e = IngestError(in / "broken.mp4");
  EXPECT_NE(e.find("broken.mp4"), std::string::npos) << e;
}

TEST(Ingest, OneCameraPerImageSizeByDefault) {
  // As COLMAP groups cameras: a folder of two cameras' photos gets two cameras, not an error.
  test::TempDir in("ingest-in"), out("ingest-out"), single("ingest-single"), each("ingest-each");
  cv::imwrite(in / "a.png", Pattern(64, 48));
  cv::imwrite(in / "b.png", Pattern(80, 48));
  cv::imwrite(in / "c.png", Pattern(64, 48));
  EXPECT_EQ(RunIngest(in.path(), out / "frames", IngestOptions{}).frames, 3);
  auto frames = LoadFrames(out / "frames", false);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_NE(frames[0].camera_id, frames[1].camera_id);
  EXPECT_EQ(frames[0].camera_id, frames[2].camera_id);
  // One camera for all is refused for mixed sizes, naming the image and the fix.
  IngestOptions o;
  o.camera = "single";
  std::string e;
  try {
    RunIngest(in.path(), single / "frames", o);
  } catch (const Error& err) {
    e = err.what();
  }
  EXPECT_NE(e.find("b.png"), std::string::npos) << e;
  EXPECT_NE(e.find("--camera"), std::string::npos) << e;
  o.camera = "per-image";
  EXPECT_EQ(RunIngest(in.path(), each / "frames", o).frames, 3);
  frames = LoadFrames(each / "frames", false);
  EXPECT_NE(frames[0].camera_id, frames[2].camera_id);
  o.camera = "sideways";
  EXPECT_THROW(RunIngest(in.path(), each / "frames2", o), Error);
}

// Photos are not copied: the workspace refers to the originals by path and digest, and a photo
// that changed or went away after ingest is refused by name. --Ingest.copy_images stores PNGs.
TEST(Ingest, PhotosAreReferredToNotCopied) {
  test::TempDir in("ingest-in"), out("ingest-out"), copied("ingest-copied");
  cv::imwrite(in / "a.png", Pattern(64, 48));
  cv::imwrite(in / "b.png", Pattern(64, 48));
  ASSERT_EQ(RunIngest(in.path(), out / "frames", IngestOptions{}).frames, 2);
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(out / "frames")) pngs += e.path().extension() == ".png";
  EXPECT_EQ(pngs, 0);
  auto frames = LoadFrames(out / "frames", true);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[1].image.cols, 64);
  cv::imwrite(in / "b.png", Pattern(64, 48));  // other random pixels
  std::string e;
  try {
    LoadFrames(out / "frames", true);
  } catch (const Error& err) {
    e = err.what();
  }
  EXPECT_NE(e.find("b.png"), std::string::npos) << e;
  EXPECT_NE(e.find("changed since ingest"), std::string::npos) << e;
  IngestOptions o;
  o.copy_images = true;
  ASSERT_EQ(RunIngest(in.path(), copied / "frames", o).frames, 2);
  fs::remove(in / "a.png");  // the copies stand on their own
  EXPECT_EQ(LoadFrames(copied / "frames", true).size(), 2u);
}

TEST(Ingest, PerFolderGivesEachSubfolderACamera) {
  test::TempDir in("ingest-in"), out("ingest-out");
  fs::create_directories(in / "left");
  fs::create_directories(in / "right");
  cv::imwrite(in / "left/l0.png", Pattern(64, 48));
  cv::imwrite(in / "left/l1.png", Pattern(64, 48));
  cv::imwrite(in / "right/r0.png", Pattern(64, 48));
  IngestOptions o;
  o.camera = "per-folder";
  EXPECT_EQ(RunIngest(in.path(), out / "frames", o).frames, 3);
  const auto frames = LoadFrames(out / "frames", false);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].camera_id, frames[1].camera_id);
  EXPECT_NE(frames[0].camera_id, frames[2].camera_id);
  // Two subfolders holding the same file name: refused (frames are known by name).
  cv::imwrite(in / "right/l0.png", Pattern(64, 48));
  EXPECT_THROW(RunIngest(in.path(), out / "frames2", o), Error);
}

TEST(Ingest, SkipBadKeepsTheGoodFrames) {
  test::TempDir in("ingest-in"), out("ingest-out");
  cv::imwrite(in / "a.png", Pattern(64, 48));
  cv::imwrite(in / "c.png", Pattern(64, 48));
  std::ofstream(in / "b.png").close();
  IngestOptions o;
  o.skip_bad = true;
  const IngestReport rep = RunIngest(in.path(), out / "frames", o);
  EXPECT_EQ(rep.frames, 2);
  ASSERT_EQ(rep.problems.size(), 1u);
  EXPECT_NE(rep.problems[0].find("b.png"), std::string::npos);
}

TEST(Ingest, CliExitsNonZeroWithOneLine) {
  test::TempDir in("ingest-in"), ws("ingest-ws");
  fs::create_directories(in / "empty");
  std::string out;
  EXPECT_EQ(test::RunDage("reconstruct " + (in / "empty") + " -o " + ws.path(), &out), 2);
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_NE(out.find("dage: error: "), std::string::npos) << out;
}
