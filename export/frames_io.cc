#include "export/frames_io.h"

#include <filesystem>
#include <nlohmann/json.hpp>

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
      if (with_images) {
        // A stored frame, or the original photo the workspace refers to (checked by its digest).
        std::string path;
        if (fj.contains("file")) {
          path = dir + "/" + fj["file"].get<std::string>();
        } else {
          path = fj.at("source").get<std::string>();
          if (!fs::exists(path)) Fail(path, "is gone since ingest (the workspace refers to the original photos)", "restore it, or re-run ingest");
          if (HashFile(path) != fj.at("digest").get<std::string>()) Fail(path, "changed since ingest", "re-run ingest (or restore the file)");
        }
        f.image = ReadImageRgb8(path);
        if (f.image.cols != f.width || f.image.rows != f.height) Fail(path, "size differs from frames.json", "re-run ingest");
      }
      frames.push_back(std::move(f));
    }
  } catch (const nlohmann::json::exception& e) {
    Fail(dir + "/frames.json", std::string("malformed (") + e.what() + ")", "re-run ingest");
  }
  return frames;
}

}  // namespace dage
