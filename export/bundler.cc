#include "export/bundler.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {
namespace fs = std::filesystem;

std::string BundlerImageName(const std::string& name) {
  std::string ext = fs::path(name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  // A name without an extension OpenCV can encode (video frames: "clip_000012") gets ".png".
  static const char* kEncodable[] = {".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp", ".ppm", ".pgm"};
  for (const char* e : kEncodable)
    if (ext == e) return name;
  return name + ".png";
}

// Bundler v0.3: cameras look down -z with y up, so R and t flip their y and z rows; image
// coordinates are relative to the image centre with y up.
void WriteBundler(const std::string& dir, const ColmapModel& m, const std::map<std::string, std::string>& frame_files) {
  std::ostringstream b, l;
  b.precision(12);
  b << "# Bundle file v0.3\n" << m.images.size() << " " << m.points.size() << "\n";
  std::map<uint32_t, int> index;
  for (const auto& [id, im] : m.images) {
    const int k = int(index.size());
    index[id] = k;
    const auto& cam = m.cameras.at(im.camera_id);
    // Bundler's lens is the radial part of COLMAP's (k1, k2 on normalised coordinates); it has
    // no tangential terms and takes the principal point at the image centre.
    const Intrinsics in = IntrinsicsOfColmapCamera(cam);
    const LensCoefficients lens = in.Lens();
    b << 0.5 * (in.fx + in.fy) << " " << lens[0] << " " << lens[1] << "\n";
    Eigen::Matrix3d R = Eigen::Quaterniond(im.qvec[0], im.qvec[1], im.qvec[2], im.qvec[3]).toRotationMatrix();
    Eigen::Vector3d t(im.tvec[0], im.tvec[1], im.tvec[2]);
    R.row(1) *= -1; R.row(2) *= -1; t(1) *= -1; t(2) *= -1;
    for (int r = 0; r < 3; ++r) b << R(r, 0) << " " << R(r, 1) << " " << R(r, 2) << "\n";
    b << t(0) << " " << t(1) << " " << t(2) << "\n";
    l << "images/" << BundlerImageName(im.name) << "\n";
  }
  for (const auto& [id, p] : m.points) {
    b << p.xyz[0] << " " << p.xyz[1] << " " << p.xyz[2] << "\n" << int(p.rgb[0]) << " " << int(p.rgb[1]) << " " << int(p.rgb[2]) << "\n" << p.track.size();
    for (const auto& t : p.track) {
      const auto& im = m.images.at(t.image_id);
      const auto& cam = m.cameras.at(im.camera_id);
      const auto& o = im.points2d[t.point2d_idx];
      b << " " << index[t.image_id] << " " << t.point2d_idx << " " << o.x - cam.width / 2.0 << " " << cam.height / 2.0 - o.y;
    }
    b << "\n";
  }
  fs::create_directories(dir + "/images");
  WriteFileAtomically(dir + "/bundle.out", b.str());
  WriteFileAtomically(dir + "/list.txt", l.str());
  // MeshLab resolves list.txt entries relative to bundle.out. Each image is encoded in the format
  // its name says (a .jpg name holds JPEG bytes), from the ingested frame.
  for (const auto& [id, im] : m.images) {
    const auto it = frame_files.find(im.name);
    if (it == frame_files.end()) continue;
    const std::string dst = dir + "/images/" + BundlerImageName(im.name);
    if (fs::path(dst).extension() == fs::path(it->second).extension()) {
      WriteFileAtomically(dst, ReadFile(it->second));  // already in that format: the same bytes
      continue;
    }
    const cv::Mat img = cv::imread(it->second, cv::IMREAD_UNCHANGED);
    if (img.empty()) Fail(it->second, "cannot read the ingested frame", "re-run ingest");
    WriteAtomically(dst, [&](const std::string& tmp) {
      if (!cv::imwrite(tmp, img, {cv::IMWRITE_JPEG_QUALITY, 95})) Fail(dst, "cannot write image", "check disk space");
    });
  }
}


}  // namespace dage
