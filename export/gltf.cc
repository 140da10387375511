// The only file that includes tinygltf (Debian's shared libtinygltf provides the implementation).
#include "export/gltf.h"

#include <tiny_gltf.h>

#include <cstring>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {
namespace {

int AddBuffer(tinygltf::Model& m, const void* data, size_t bytes, int target) {
  auto& buf = m.buffers[0].data;
  while (buf.size() % 4) buf.push_back(0);
  const size_t off = buf.size();
  buf.resize(off + bytes);
  std::memcpy(buf.data() + off, data, bytes);
  tinygltf::BufferView bv;
  bv.buffer = 0;
  bv.byteOffset = off;
  bv.byteLength = bytes;
  bv.target = target;
  m.bufferViews.push_back(bv);
  return int(m.bufferViews.size() - 1);
}

int AddAccessor(tinygltf::Model& m, int view, int comp, int type, size_t count, std::vector<double> mn = {}, std::vector<double> mx = {}) {
  tinygltf::Accessor a;
  a.bufferView = view;
  a.componentType = comp;
  a.type = type;
  a.count = count;
  a.minValues = mn;
  a.maxValues = mx;
  if (comp == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) a.normalized = true;
  m.accessors.push_back(a);
  return int(m.accessors.size() - 1);
}

void AddPrimitive(tinygltf::Model& m, const std::vector<Eigen::Vector3f>& pos, const std::vector<std::array<uint8_t, 3>>& col,
                  const std::vector<uint32_t>& idx, int mode) {
  if (pos.empty()) return;
  Eigen::Vector3f lo = pos[0], hi = pos[0];
  for (const auto& p : pos) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
  std::vector<float> flat;
  for (const auto& p : pos) flat.insert(flat.end(), {p.x(), p.y(), p.z()});
  tinygltf::Primitive prim;
  prim.mode = mode;
  const int pv = AddBuffer(m, flat.data(), flat.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["POSITION"] = AddAccessor(m, pv, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, pos.size(), {lo.x(), lo.y(), lo.z()}, {hi.x(), hi.y(), hi.z()});
  if (col.size() == pos.size()) {
    std::vector<uint8_t> c4;
    for (const auto& c : col) c4.insert(c4.end(), {c[0], c[1], c[2], 255});
    const int cv = AddBuffer(m, c4.data(), c4.size(), TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.attributes["COLOR_0"] = AddAccessor(m, cv, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_VEC4, col.size());
  }
  if (!idx.empty()) {
    const int iv = AddBuffer(m, idx.data(), idx.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    prim.indices = AddAccessor(m, iv, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, idx.size());
  }
  tinygltf::Mesh mesh;
  mesh.primitives.push_back(prim);
  m.meshes.push_back(mesh);
  tinygltf::Node node;
  node.mesh = int(m.meshes.size() - 1);
  m.nodes.push_back(node);
  m.scenes[0].nodes.push_back(int(m.nodes.size() - 1));
}

}  // namespace

void WriteGlb(const std::string& path, const PointCloud* cloud, const TriangleMesh* mesh, const Prediction& pred) {
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "dage";
  m.buffers.resize(1);
  m.scenes.resize(1);
  m.defaultScene = 0;
  if (mesh && !mesh->faces.empty()) {
    std::vector<uint32_t> idx;
    for (const auto& f : mesh->faces) idx.insert(idx.end(), {uint32_t(f[0]), uint32_t(f[1]), uint32_t(f[2])});
    AddPrimitive(m, mesh->vertices, mesh->colors, idx, TINYGLTF_MODE_TRIANGLES);
  } else if (cloud && cloud->size()) {
    AddPrimitive(m, cloud->points, cloud->colors, {}, TINYGLTF_MODE_POINTS);
  }
  // Camera frusta: apex plus the four image corners at a depth of 5 % of the camera spread.
  std::vector<Eigen::Vector3f> fp;
  std::vector<std::array<uint8_t, 3>> fc;
  std::vector<uint32_t> fi;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
  for (const auto& f : pred.frames)
    if (f.registered) { lo = lo.cwiseMin(f.pose.t * pred.metric_scale); hi = hi.cwiseMax(f.pose.t * pred.metric_scale); }
  const double size = std::max(1e-3, 0.05 * (hi - lo).norm());
  for (const auto& f : pred.frames) {
    if (!f.registered || !f.intrinsics.Valid()) continue;
    const uint32_t base = uint32_t(fp.size());
    const Eigen::Vector3d c = f.pose.t * pred.metric_scale;
    fp.push_back(c.cast<float>());
    const double W = f.intrinsics.width, H = f.intrinsics.height;
    for (auto [u, v] : {std::pair<double, double>{0, 0}, {W, 0}, {W, H}, {0, H}}) {
      const Eigen::Vector3d r = f.intrinsics.Unproject(u - 0.5, v - 0.5) * size;
      fp.push_back((f.pose.R * r + c).cast<float>());
    }
    for (int k = 0; k < 5; ++k) fc.push_back({230, 60, 60});
    for (uint32_t k = 1; k <= 4; ++k) fi.insert(fi.end(), {base, base + k, base + k, base + (k % 4) + 1});
  }
  AddPrimitive(m, fp, fc, fi, TINYGLTF_MODE_LINE);
  WriteAtomically(path, [&](const std::string& tmp) {
    tinygltf::TinyGLTF gltf;
    if (!gltf.WriteGltfSceneToFile(&m, tmp, true, true, false, true)) Fail(tmp, "cannot write glTF", "check disk space");
  });
}

}  // namespace dage
