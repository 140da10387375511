#include "stages/ingest/ingest.h"

#include <fnmatch.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "base/progress.h"
#include "base/atomic_file.h"
#include "base/content_hash.h"
#include "base/error.h"
#include "export/image_io.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;

namespace {

std::string FrameFile(int i) {
  char b[32];
  std::snprintf(b, sizeof b, "%05d.png", i);
  return b;
}

void SaveFrame(const std::string& dir, int index, const Frame& f) {
  cv::Mat bgr;
  cv::cvtColor(f.image, bgr, cv::COLOR_RGB2BGR);
  WriteAtomically(dir + "/" + FrameFile(index), [&](const std::string& tmp) {
    if (!cv::imwrite(tmp, bgr, {cv::IMWRITE_PNG_COMPRESSION, 1})) Fail(tmp, "cannot write frame", "check free disk space and permissions");
  });
}

nlohmann::json FrameJson(const Frame& f, int i, const std::string& source) {
  nlohmann::json j = {{"name", f.name}, {"file", FrameFile(i)}, {"source", source}, {"width", f.width}, {"height", f.height},
                      {"camera_id", f.camera_id}};
  if (f.focal_mm) j["focal_mm"] = *f.focal_mm;
  if (f.focal_35mm) j["focal_35mm"] = *f.focal_35mm;
  if (!f.exif_camera.empty()) j["exif_camera"] = f.exif_camera;
  if (f.focal_plane_px_per_mm) j["focal_plane_px_per_mm"] = *f.focal_plane_px_per_mm;
  return j;
}

// Camera ids as COLMAP's feature extractor groups images: by default one camera per (EXIF make
// and model, EXIF focal, image size), so a folder of two phones' photos gets two cameras.
class CameraGroups {
 public:
  CameraGroups(IngestOptions::Grouping g, const std::string& input) : grouping_(g), input_(input) {}
  int IdOf(const Frame& f, const std::string& source, int index) {
    std::string key;
    switch (grouping_) {
      case IngestOptions::Grouping::kSingle: return 0;
      case IngestOptions::Grouping::kPerImage: return index;
      case IngestOptions::Grouping::kPerFolder: key = fs::path(source).parent_path().lexically_relative(input_).string(); break;
      case IngestOptions::Grouping::kAuto: {
        std::ostringstream k;
        k << f.exif_camera << '|' << (f.focal_mm ? *f.focal_mm : 0.0) << '|' << (f.focal_35mm ? *f.focal_35mm : 0.0) << '|' << f.width << 'x' << f.height;
        key = k.str();
        break;
      }
    }
    return ids_.emplace(key, int(ids_.size())).first->second;
  }

 private:
  IngestOptions::Grouping grouping_;
  std::string input_;
  std::map<std::string, int> ids_;
};

void CheckResolutions(const std::vector<Frame>& frames, const IngestOptions& opt, std::vector<std::string>& problems) {
  if (opt.CameraGrouping() != IngestOptions::Grouping::kSingle || frames.empty()) return;
  for (const auto& f : frames)
    if (f.width != frames[0].width || f.height != frames[0].height)
      problems.push_back(f.name + ": resolution " + std::to_string(f.width) + "x" + std::to_string(f.height) + " differs from " +
                         frames[0].name + " (" + std::to_string(frames[0].width) + "x" + std::to_string(frames[0].height) +
                         "), but --camera single gives all frames one camera; leave --camera out (one camera per size and EXIF camera) for mixed sources");
}

IngestReport IngestVideo(const std::string& input, const std::string& dir, const IngestOptions& opt) {
  // FFmpeg, named: letting OpenCV try every backend it was built with (GStreamer, V4L, ...)
  // makes the result and the messages depend on the machine's plugins.
  cv::VideoCapture cap(input, cv::CAP_FFMPEG);
  if (!cap.isOpened()) Fail(input, "cannot be opened as a video", "check the file or convert it to mp4 (H.264)");
  IngestReport rep;
  nlohmann::json frames = nlohmann::json::array();
  const double total = cap.get(cv::CAP_PROP_FRAME_COUNT);
  Progress prog("ingest", total > 0 ? int(total) : 0);
  cv::Mat bgr;
  int index = 0, kept = 0;
  const std::string base = fs::path(input).stem().string();
  while (cap.read(bgr)) {
    prog.Tick();
    if (index++ % std::max(1, opt.every) != 0) continue;
    Frame f;
    char nm[64];
    std::snprintf(nm, sizeof nm, "%s_%06d", base.c_str(), index - 1);
    f.name = nm;
    cv::cvtColor(bgr, f.image, cv::COLOR_BGR2RGB);
    f.width = f.image.cols;
    f.height = f.image.rows;
    SaveFrame(dir, kept, f);
    frames.push_back(FrameJson(f, kept, input));
    ++kept;
    if (opt.max_frames > 0 && kept >= opt.max_frames) break;
  }
  prog.Done();
  if (kept == 0) Fail(input, "contains no decodable frames", "check the video file");
  rep.frames = kept;
  WriteFileAtomically(dir + "/frames.json", nlohmann::json({{"input", input}, {"frames", frames}}).dump(1));
  return rep;
}

}  // namespace

IngestOptions::Grouping IngestOptions::CameraGrouping() const {
  if (camera == "auto") return Grouping::kAuto;
  if (camera == "single") return Grouping::kSingle;
  if (camera == "per-folder") return Grouping::kPerFolder;
  if (camera == "per-image") return Grouping::kPerImage;
  Fail("--camera", "unknown camera grouping '" + camera + "'", "use auto, single, per-folder or per-image");
}

IngestReport RunIngest(const std::string& input, const std::string& dir, const IngestOptions& opt) {
  if (!fs::exists(input)) Fail(input, "does not exist", "give a folder of images or a video file");
  fs::create_directories(dir);
  if (fs::is_regular_file(input)) {
    if (!HasVideoExtension(input) && !HasImageExtension(input)) Fail(input, "is neither an image folder nor a video", "give a folder of images or a video file (.mp4, .avi, .mov, .mkv)");
    if (HasVideoExtension(input)) return IngestVideo(input, dir, opt);
  }
  std::vector<std::string> files;
  if (fs::is_directory(input) && opt.CameraGrouping() == IngestOptions::Grouping::kPerFolder) {
    // One camera per subfolder (a rig's cameras, or two photographers' folders).
    for (const auto& e : fs::recursive_directory_iterator(input))
      if (e.is_regular_file()) files.push_back(e.path().string());
  } else if (fs::is_directory(input)) {
    for (const auto& e : fs::directory_iterator(input))
      if (e.is_regular_file()) files.push_back(e.path().string());
  } else {
    files.push_back(input);
  }
  std::sort(files.begin(), files.end());
  IngestReport rep;
  std::vector<std::string> images;
  for (const auto& f : files) {
    if (!opt.glob.empty() && ::fnmatch(opt.glob.c_str(), fs::path(f).filename().c_str(), 0) != 0) continue;
    if (HasImageExtension(f)) images.push_back(f);
    else rep.ignored.push_back(fs::path(f).filename().string());
  }
  if (images.empty()) {
    Fail(input, files.empty() ? "is an empty folder" : "holds no image files (" + std::to_string(files.size()) + " other files)",
         "give a folder of .jpg/.png/.tif images or a video file");
  }
  std::vector<std::string> selected;
  for (size_t i = 0; i < images.size(); i += std::max(1, opt.every)) selected.push_back(images[i]);
  // Check every header first, so a bad file fails the run before any work is done.
  std::vector<Frame> frames;
  std::vector<std::string> sources;
  for (const auto& path : selected) {
    try {
      const ImageHeader h = ReadImageHeader(path);
      const long long px = (long long)h.width * h.height;
      if (px > opt.max_pixels)
        Fail(path, "is " + std::to_string(h.width) + "x" + std::to_string(h.height) + " pixels, over the limit of " + std::to_string(opt.max_pixels),
             "downscale it or raise --max-pixels");
      if (std::min(h.width, h.height) < opt.min_side)
        Fail(path, "is only " + std::to_string(h.width) + "x" + std::to_string(h.height) + " pixels", "remove it or pass --skip-bad");
      Frame f;
      f.name = fs::path(path).filename().string();
      const bool swap = h.orientation >= 5 && h.orientation <= 8;
      f.width = swap ? h.height : h.width;
      f.height = swap ? h.width : h.height;
      f.focal_mm = h.focal_mm;
      f.focal_35mm = h.focal_35mm;
      f.focal_plane_px_per_mm = h.focal_plane_px_per_mm;
      f.exif_camera = h.camera_make.empty() && h.camera_model.empty() ? "" : h.camera_make + " " + h.camera_model;
      frames.push_back(f);
      sources.push_back(path);
    } catch (const Error& e) {
      rep.problems.push_back(e.what());
    }
    if (opt.max_frames > 0 && int(frames.size()) >= opt.max_frames) break;
  }
  CheckResolutions(frames, opt, rep.problems);
  {
    // Frames are known by their file names (outputs, --gt, --intrinsics rig files): one name, one image.
    std::set<std::string> seen;
    for (size_t i = 0; i < frames.size(); ++i)
      if (!seen.insert(frames[i].name).second)
        Fail(sources[i], "has the same file name as another input image", "rename one of them (frames are known by their file names)");
  }
  if (!rep.problems.empty() && !opt.skip_bad) {
    std::string msg = rep.problems.front();
    if (rep.problems.size() > 1) msg += " (and " + std::to_string(rep.problems.size() - 1) + " more problems; pass --skip-bad to skip bad files)";
    throw Error(msg);
  }
  Progress prog("ingest", int(frames.size()));
  CameraGroups camera_ids(opt.CameraGrouping(), input);
  nlohmann::json out = nlohmann::json::array();
  int kept = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    Frame& f = frames[i];
    try {
      f.image = ReadImageRgb8(sources[i]);
      if (f.image.cols != f.width || f.image.rows != f.height) {
        f.width = f.image.cols;
        f.height = f.image.rows;
      }
    } catch (const Error& e) {
      if (!opt.skip_bad) throw;
      rep.problems.push_back(e.what());
      continue;
    }
    if (opt.CameraGrouping() == IngestOptions::Grouping::kSingle && kept > 0 &&
        (f.width != out[0]["width"].get<int>() || f.height != out[0]["height"].get<int>())) {
      rep.problems.push_back(f.name + ": resolution differs; skipped");
      continue;
    }
    f.camera_id = camera_ids.IdOf(f, sources[i], kept);
    const std::string source = fs::absolute(sources[i]).lexically_normal().string();
    if (opt.copy_images) {
      SaveFrame(dir, kept, f);
      out.push_back(FrameJson(f, kept, source));
    } else {
      // The workspace refers to the photo itself (a 300-photo 24 MP collection is not copied);
      // its digest lets later stages refuse a file that changed since.
      nlohmann::json j = FrameJson(f, kept, source);
      j.erase("file");
      j["digest"] = HashFile(source);
      out.push_back(std::move(j));
    }
    ++kept;
    f.image.release();
    prog.Tick();
  }
  prog.Done();
  if (kept == 0) Fail(input, "no readable images remain", "fix or replace the input images");
  rep.frames = kept;
  WriteFileAtomically(dir + "/frames.json", nlohmann::json({{"input", input}, {"frames", out}}).dump(1));
  return rep;
}

}  // namespace dage
