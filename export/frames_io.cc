#include "export/frames_io.h"

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "export/image_io.h"
#include "scene/json_utils.h"

namespace dage {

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
      f.from_video = HasVideoExtension(fj.value("source", ""));
      if (with_images) {
        f.image = ReadImageRgb8(dir + "/" + fj.at("file").get<std::string>());
        if (f.image.cols != f.width || f.image.rows != f.height) Fail(dir + "/" + fj.at("file").get<std::string>(), "size differs from frames.json", "re-run ingest");
      }
      frames.push_back(std::move(f));
    }
  } catch (const nlohmann::json::exception& e) {
    Fail(dir + "/frames.json", std::string("malformed (") + e.what() + ")", "re-run ingest");
  }
  return frames;
}

}  // namespace dage
