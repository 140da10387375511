// The dataset loaders' text formats. The first byte picks the format; the rest (split by
// "\n====\n" where a format has several files) becomes its files, beside a tiny image "a.png"
// that the files may name: Middlebury *_par.txt, 7-Scenes pose + intrinsics, TUM rgb/groundtruth,
// transforms.json, plain pose lists, DTU MVSNet cams, and .npy arrays.
#include <opencv2/imgcodecs.hpp>

#include "datasets/loaders.h"
#include "fuzz/fuzz_util.h"
#include "base/error.h"
#include "export/npy_io.h"

namespace fs = std::filesystem;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dage::fuzz;
  if (size < 1) return 0;
  const int kind = data[0] % 7;
  const std::string dir = Scratch() + "/ds";
  fs::remove_all(dir);
  fs::create_directories(dir);
  cv::imwrite(dir + "/a.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar(1, 2, 3)));
  const auto parts = SplitParts(data + 1, size - 1, 3);
  try {
    switch (kind) {
      case 0:
        WriteText(dir + "/x_par.txt", parts[0]);
        (void)dage::LoadMiddlebury(dir);
        break;
      case 1:
        cv::imwrite(dir + "/frame-000000.color.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar(1, 2, 3)));
        WriteText(dir + "/frame-000000.pose.txt", parts[0]);
        WriteText(dir + "/camera-intrinsics.txt", parts[1]);
        (void)dage::Load7Scenes(dir);
        break;
      case 2:
        WriteText(dir + "/rgb.txt", parts[0]);
        WriteText(dir + "/groundtruth.txt", parts[1]);
        WriteText(dir + "/intrinsics.txt", parts[2]);
        (void)dage::LoadTum(dir);
        break;
      case 3:
        WriteText(dir + "/transforms.json", parts[0]);
        (void)dage::LoadTransformsJson(dir + "/transforms.json");
        break;
      case 4:
        WriteText(dir + "/poses.txt", parts[0]);
        (void)dage::LoadPlainPoses(dir + "/poses.txt");
        break;
      case 5:
        fs::create_directories(dir + "/cams");
        fs::create_directories(dir + "/images");
        cv::imwrite(dir + "/images/00000000.png", cv::Mat(4, 6, CV_8UC3, cv::Scalar(1, 2, 3)));
        WriteText(dir + "/cams/00000000_cam.txt", parts[0]);
        (void)dage::LoadDtuMvsnet(dir);
        break;
      case 6:
        WriteText(dir + "/a.npy", std::string(reinterpret_cast<const char*>(data + 1), size - 1));
        (void)dage::ReadNpy(dir + "/a.npy");
        break;
    }
  } catch (const dage::Error&) {
  }
  return 0;
}
