#include "export/frames_io.h"

#include <filesystem>
#include <nlohmann/json.hpp>

#include "base/path_exists.h"
#include "base/content_hash.h"
#include "base/error.h"
#include "export/image_io.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;

std::vector<Frame> LoadFrames(const std::string& dir, bool with_images) {
  const nlohmann::json j = ReadJsonFile(dir + "/frames.json");
  std::vector<Frame> frames;
  try {
    for (const auto& fj : j.at("frames")) {
      Frame f;
      f.name = fj.at("name");
      f.width = fj.at("width");
      f.height = fj.at("height");
      f.camera_id = fj.value("camera_id", 0);
      if (fj.contains("focal_mm")) f.focal_mm = fj["focal_mm"].get<double>();
      if (fj.contains("focal_35mm")) f.focal_35mm = fj["focal_35mm"].get<double>();
      f.exif_camera = fj.value("exif_camera", "");
      if (fj.contains("focal_plane_px_per_mm")) f.focal_plane_px_per_mm = fj["focal_plane_px_per_mm"].get<double>();
      f.from_video = HasVideoExtension(fj.value("source", ""));
      // A stored frame, or the original photo the workspace refers to (checked by its digest).
      if (fj.contains("file")) {
        f.image_path = dir + "/" + fj["file"].get<std::string>();
      } else {
        f.image_path = fj.at("source").get<std::string>();
        f.image_digest = fj.at("digest").get<std::string>();
      }
      if (with_images) f.image = LoadFrameImage(f);
      frames.push_back(std::move(f));
    }
  } catch (const nlohmann::json::exception& e) {
    Fail(dir + "/frames.json", std::string("malformed (") + e.what() + ")", "re-run ingest");
  }
  return frames;
}

cv::Mat LoadFrameImage(const Frame& f) {
  const std::string& path = f.image_path;
  if (path.empty()) Fail(f.name, "has no image file recorded", "re-run ingest");
  if (!f.image_digest.empty()) {
    if (!PathExists(path)) Fail(path, "is gone since ingest (the workspace refers to the original photos)", "restore it, or re-run ingest");
    if (HashFile(path) != f.image_digest) Fail(path, "changed since ingest", "re-run ingest (or restore the file)");
  }
  cv::Mat image = ReadImageRgb8(path);
  if (image.cols != f.width || image.rows != f.height) Fail(path, "size differs from frames.json", "re-run ingest");
  return image;
}

}  // namespace dage
