#include "stages/export/export_stage.h"

#include <Eigen/Geometry>
#include <filesystem>
#include <sstream>

#include "scene/atomic_file.h"
#include "scene/error.h"
#include "scene/ply_io.h"
#include "stages/export/dense_workspace.h"
#include "stages/export/gltf_writer.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string t;
  while (std::getline(ss, t, ',')) if (!t.empty()) out.push_back(t);
  return out;
}

// Bundler v0.3: cameras look down -z with y up, so R and t flip their y and z rows; image
// coordinates are relative to the image centre with y up.
void WriteBundler(const std::string& dir, const ColmapModel& m) {
  std::ostringstream b, l;
  b.precision(12);
  b << "# Bundle file v0.3\n" << m.images.size() << " " << m.points.size() << "\n";
  std::map<uint32_t, int> index;
  for (const auto& [id, im] : m.images) {
    const int k = int(index.size());
    index[id] = k;
    const auto& cam = m.cameras.at(im.camera_id);
    const ColmapPinhole pin = ColmapPinholeOf(cam);
    const double f = 0.5 * (pin.fx + pin.fy);
    b << f << " 0 0\n";
    Eigen::Matrix3d R = Eigen::Quaterniond(im.qvec[0], im.qvec[1], im.qvec[2], im.qvec[3]).toRotationMatrix();
    Eigen::Vector3d t(im.tvec[0], im.tvec[1], im.tvec[2]);
    R.row(1) *= -1; R.row(2) *= -1; t(1) *= -1; t(2) *= -1;
    for (int r = 0; r < 3; ++r) b << R(r, 0) << " " << R(r, 1) << " " << R(r, 2) << "\n";
    b << t(0) << " " << t(1) << " " << t(2) << "\n";
    l << "images/" << im.name << "\n";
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
  WriteFileAtomically(dir + "/bundle.out", b.str());
  WriteFileAtomically(dir + "/list.txt", l.str());
}

}  // namespace

void RunExport(const std::string& frames_dir, const std::vector<Frame>& frames, const Prediction& pred, const std::string& cloud_ply,
               const std::string& mesh_ply, const std::string& out_dir, const ExportOptions& opt) {
  const auto formats = Split(opt.formats);
  for (const auto& f : formats)
    if (f != "colmap-bin" && f != "colmap-txt" && f != "dense" && f != "ply" && f != "bundler" && f != "glb")
      Fail("--format", "unknown format '" + f + "'", "use colmap-bin, colmap-txt, dense, ply, bundler, glb");
  auto want = [&](const char* f) { return std::find(formats.begin(), formats.end(), f) != formats.end(); };
  const ColmapModel model = BuildColmapModel(frames, pred, opt);
  ValidateColmapModel(model, out_dir);
  if (want("colmap-bin")) WriteColmapBinary(model, out_dir + "/sparse/0");
  if (want("colmap-txt")) WriteColmapText(model, out_dir + "/sparse_txt/0");
  if (want("dense")) WriteDenseWorkspace(out_dir + "/dense", frames, pred, model);
  PointCloud cloud;
  TriangleMesh mesh;
  if (!cloud_ply.empty()) cloud = ReadPlyCloud(cloud_ply);
  if (!mesh_ply.empty()) mesh = ReadPlyMesh(mesh_ply);
  if (want("ply")) {
    if (cloud.size()) WritePly(out_dir + "/model.ply", cloud, opt.ascii_ply);
    if (!mesh.faces.empty()) WritePly(out_dir + "/mesh.ply", mesh, opt.ascii_ply);
    PointCloud sparse;
    for (const auto& [id, p] : model.points) {
      sparse.points.emplace_back(float(p.xyz[0]), float(p.xyz[1]), float(p.xyz[2]));
      sparse.colors.push_back(p.rgb);
    }
    WritePly(out_dir + "/sparse.ply", sparse, opt.ascii_ply);
  }
  if (want("bundler")) {
    WriteBundler(out_dir + "/bundler", model);
    // MeshLab resolves list.txt entries relative to bundle.out.
    fs::create_directories(out_dir + "/bundler/images");
    for (size_t i = 0; i < frames.size() && i < pred.frames.size(); ++i) {
      if (!pred.frames[i].registered) continue;
      char src[32];
      std::snprintf(src, sizeof src, "%05zu.png", i);
      const std::string dst = out_dir + "/bundler/images/" + pred.frames[i].name;
      std::error_code ec;
      fs::copy_file(frames_dir + "/" + src, dst, fs::copy_options::overwrite_existing, ec);
      if (ec) Fail(dst, "cannot copy image: " + ec.message(), "check disk space");
    }
  }
  if (want("glb")) WriteGlb(out_dir + "/scene.glb", cloud.size() ? &cloud : nullptr, mesh.faces.empty() ? nullptr : &mesh, pred);
}

}  // namespace dage
