#include "export/image_io.h"

#include <exiv2/exiv2.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "base/path_exists.h"
#include "base/error.h"

namespace dage {
namespace fs = std::filesystem;

static std::string LowerExt(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), ::tolower);
  return e;
}

bool HasImageExtension(const std::string& path) {
  const std::string e = LowerExt(path);
  // Every still-image format OpenCV's imread decodes (imgcodecs), by extension.
  static const char* kExt[] = {".jpg", ".jpeg", ".jpe", ".png", ".tif", ".tiff", ".bmp", ".dib", ".webp", ".ppm", ".pgm", ".pbm",
                               ".pnm", ".pam", ".pfm", ".sr", ".ras", ".jp2", ".exr", ".hdr", ".pic", ".avif"};
  for (const char* k : kExt)
    if (e == k) return true;
  return false;
}

bool HasVideoExtension(const std::string& path) {
  const std::string e = LowerExt(path);
  return e == ".mp4" || e == ".avi" || e == ".mov" || e == ".mkv" || e == ".webm" || e == ".m4v";
}

static std::optional<double> RationalTag(const Exiv2::ExifData& exif, const char* key) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end() || it->count() == 0) return std::nullopt;
  const double v = it->toFloat(0);
  if (!(v > 0) || !std::isfinite(v)) return std::nullopt;
  return v;
}

ImageHeader ReadImageHeader(const std::string& path) {
  if (!PathExists(path)) Fail(path, "does not exist", "check the path");
  if (!fs::is_regular_file(path)) Fail(path, "is not a regular file (a folder?)", "name an image file");
  if (fs::file_size(path) == 0) Fail(path, "is an empty (zero-byte) file", "remove it or pass --skip-bad");
  ImageHeader h;
  if (Exiv2::ImageFactory::getType(path) == Exiv2::ImageType::none) {
    // A format exiv2 does not parse (PNM, PFM, EXR, HDR, ...): OpenCV decodes it for the size;
    // such files carry no EXIF.
    if (!cv::haveImageReader(path)) Fail(path, "is not an image format OpenCV can read", "convert it to PNG or JPEG, remove it or pass --skip-bad");
    cv::Mat probe = cv::imread(path, cv::IMREAD_UNCHANGED);
    if (probe.empty()) Fail(path, "is not a readable image", "remove it or pass --skip-bad");
    h.width = probe.cols;
    h.height = probe.rows;
    return h;
  }
  try {
    auto img = Exiv2::ImageFactory::open(path);
    if (!img.get()) Fail(path, "is not a readable image", "remove it or pass --skip-bad");
    img->readMetadata();
    h.width = img->pixelWidth();
    h.height = img->pixelHeight();
    const Exiv2::ExifData& exif = img->exifData();
    auto o = exif.findKey(Exiv2::ExifKey("Exif.Image.Orientation"));
    if (o != exif.end() && o->count() > 0) h.orientation = int(o->toLong(0));
    h.focal_mm = RationalTag(exif, "Exif.Photo.FocalLength");
    h.focal_35mm = RationalTag(exif, "Exif.Photo.FocalLengthIn35mmFilm");
    // Sensor resolution: the focal in pixels when no 35 mm equivalent is given.
    if (const auto res = RationalTag(exif, "Exif.Photo.FocalPlaneXResolution")) {
      const auto u = exif.findKey(Exiv2::ExifKey("Exif.Photo.FocalPlaneResolutionUnit"));
      const long unit = u != exif.end() && u->count() > 0 ? u->toLong(0) : 2;  // EXIF's default: inches
      const double mm = unit == 2 ? 25.4 : unit == 3 ? 10.0 : unit == 4 ? 1.0 : unit == 5 ? 1e-3 : 0.0;
      if (mm > 0) h.focal_plane_px_per_mm = *res / mm;
    }
    for (auto [key, out] : {std::pair{"Exif.Image.Make", &h.camera_make}, std::pair{"Exif.Image.Model", &h.camera_model}}) {
      const auto it = exif.findKey(Exiv2::ExifKey(key));
      if (it != exif.end() && it->count() > 0) *out = it->toString();
    }
  } catch (const Exiv2::AnyError& e) {
    Fail(path, std::string("is not a readable image (") + e.what() + ")", "remove it or pass --skip-bad");
  }
  const std::string ext = LowerExt(path);
  if (ext == ".jpg" || ext == ".jpeg") {
    // libjpeg only warns on a truncated stream and fills the rest grey: require the EOI marker.
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (f) {
      const long size = long(fs::file_size(path));
      const long tail = std::min<long>(size, 4096);
      std::string buf(tail, '\0');
      std::fseek(f, size - tail, SEEK_SET);
      const size_t got = std::fread(&buf[0], 1, tail, f);
      std::fclose(f);
      if (got != size_t(tail) || buf.rfind("\xff\xd9") == std::string::npos)
        Fail(path, "is a truncated JPEG (no end-of-image marker)", "re-copy the file, remove it or pass --skip-bad");
    }
  }
  if (h.width <= 0 || h.height <= 0) {
    // Some formats (e.g. certain TIFF layouts) do not expose their size to exiv2; ask OpenCV's
    // header-only path through a reduced decode.
    cv::Mat probe = cv::imread(path, cv::IMREAD_REDUCED_GRAYSCALE_8);
    if (probe.empty()) Fail(path, "is not a readable image", "remove it or pass --skip-bad");
    h.width = probe.cols * 8;
    h.height = probe.rows * 8;
  }
  return h;
}

cv::Mat ReadImageRgb8(const std::string& path) {
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    Fail(path, "cannot be decoded (" + std::string(e.err) + ")", "remove it or pass --skip-bad");
  }
  if (m.empty()) Fail(path, "cannot be decoded (corrupt or truncated?)", "remove it or pass --skip-bad");
  if (m.depth() == CV_16U) m.convertTo(m, CV_8U, 1.0 / 257.0);
  else if (m.depth() != CV_8U) {
    double lo, hi;
    cv::minMaxLoc(m.reshape(1), &lo, &hi);
    m.convertTo(m, CV_8U, hi > 1.0 ? 255.0 / hi : 255.0);
  }
  cv::Mat rgb;
  cv::cvtColor(m, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

}  // namespace dage
