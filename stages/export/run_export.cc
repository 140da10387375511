#include "stages/export/run_export.h"

#include <Eigen/Geometry>
#include <filesystem>
#include <sstream>

#include "base/atomic_file.h"
#include "base/error.h"
#include "export/ply_io.h"
#include "stages/export/dense_workspace.h"
#include "export/bundler.h"
#include "export/gltf.h"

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

}  // namespace

void RunExport(const std::vector<Frame>& frames, const Prediction& pred, const std::string& cloud_ply,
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
    std::map<std::string, std::string> frame_files;  // image name -> the file ingest recorded for it
    for (size_t i = 0; i < frames.size() && i < pred.frames.size(); ++i)
      if (!frames[i].image_path.empty()) frame_files[pred.frames[i].name] = frames[i].image_path;
    WriteBundler(out_dir + "/bundler", model, frame_files);
  }
  if (want("glb")) WriteGlb(out_dir + "/scene.glb", cloud.size() ? &cloud : nullptr, mesh.faces.empty() ? nullptr : &mesh, pred);
}

}  // namespace dage
