#include "export/ply_io.h"

#include <cstring>
#include <fstream>
#include <map>
#include <limits>
#include <cmath>
#include <algorithm>
#include <sstream>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {
namespace {

template <typename T>
void Put(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

std::string Header(bool ascii, size_t nv, bool normals, bool colors, bool conf, size_t nf, const char* scalar = "confidence") {
  std::ostringstream h;
  h << "ply\nformat " << (ascii ? "ascii" : "binary_little_endian") << " 1.0\ncomment written by dage\n";
  h << "element vertex " << nv << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (conf) h << "property float " << scalar << "\n";
  if (nf) h << "element face " << nf << "\nproperty list uchar int vertex_indices\n";
  h << "end_header\n";
  return h.str();
}

void WriteVertices(std::string& s, bool ascii, const std::vector<Eigen::Vector3f>& p, const std::vector<Eigen::Vector3f>* n,
                   const std::vector<std::array<uint8_t, 3>>* c, const std::vector<float>* conf) {
  std::ostringstream a;
  for (size_t i = 0; i < p.size(); ++i) {
    if (ascii) {
      a << p[i].x() << ' ' << p[i].y() << ' ' << p[i].z();
      if (n) a << ' ' << (*n)[i].x() << ' ' << (*n)[i].y() << ' ' << (*n)[i].z();
      if (c) a << ' ' << int((*c)[i][0]) << ' ' << int((*c)[i][1]) << ' ' << int((*c)[i][2]);
      if (conf) a << ' ' << (*conf)[i];
      a << '\n';
    } else {
      for (int k = 0; k < 3; ++k) Put<float>(s, p[i][k]);
      if (n) for (int k = 0; k < 3; ++k) Put<float>(s, (*n)[i][k]);
      if (c) for (int k = 0; k < 3; ++k) Put<uint8_t>(s, (*c)[i][k]);
      if (conf) Put<float>(s, (*conf)[i]);
    }
  }
  if (ascii) s += a.str();
}

// A cloud with its normals and colours when present, and the float scalar `values` when
// with_scalar.
void WriteCloud(const std::string& path, const PointCloud& cl, bool ascii, bool with_scalar, const std::string& scalar, const std::vector<float>& values) {
  const bool n = cl.HasNormals(), c = cl.HasColors(), f = with_scalar;
  std::string s = Header(ascii, cl.size(), n, c, f, 0, scalar.c_str());
  WriteVertices(s, ascii, cl.points, n ? &cl.normals : nullptr, c ? &cl.colors : nullptr, f ? &values : nullptr);
  WriteFileAtomically(path, s);
}

}  // namespace

void WritePly(const std::string& path, const PointCloud& cl, bool ascii) {
  WriteCloud(path, cl, ascii, !cl.confidence.empty() && cl.confidence.size() == cl.size(), "confidence", cl.confidence);
}

void WritePlyWithScalar(const std::string& path, const PointCloud& cl, const std::string& name, const std::vector<float>& values) {
  WriteCloud(path, cl, false, values.size() == cl.size(), name, values);
}

void WritePly(const std::string& path, const TriangleMesh& m, bool ascii) {
  const bool n = m.normals.size() == m.vertices.size() && !m.normals.empty();
  const bool c = m.colors.size() == m.vertices.size() && !m.colors.empty();
  std::string s = Header(ascii, m.vertices.size(), n, c, false, m.faces.size());
  WriteVertices(s, ascii, m.vertices, n ? &m.normals : nullptr, c ? &m.colors : nullptr, nullptr);
  std::ostringstream a;
  for (const auto& f : m.faces) {
    if (ascii) {
      a << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
    } else {
      Put<uint8_t>(s, 3);
      for (int k = 0; k < 3; ++k) Put<int32_t>(s, f[k]);
    }
  }
  if (ascii) s += a.str();
  WriteFileAtomically(path, s);
}

namespace {
struct Property {
  std::string name, type, list_count_type;
  bool is_list = false;
};
struct Element {
  std::string name;
  size_t count = 0;
  std::vector<Property> props;
};
size_t TypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}
double ReadBinary(const char* p, const std::string& t) {
  if (t == "char" || t == "int8") return *reinterpret_cast<const int8_t*>(p);
  if (t == "uchar" || t == "uint8") return *reinterpret_cast<const uint8_t*>(p);
  int16_t i16; uint16_t u16; int32_t i32; uint32_t u32; float f; double d;
  if (t == "short" || t == "int16") { std::memcpy(&i16, p, 2); return i16; }
  if (t == "ushort" || t == "uint16") { std::memcpy(&u16, p, 2); return u16; }
  if (t == "int" || t == "int32") { std::memcpy(&i32, p, 4); return i32; }
  if (t == "uint" || t == "uint32") { std::memcpy(&u32, p, 4); return u32; }
  if (t == "float" || t == "float32") { std::memcpy(&f, p, 4); return f; }
  std::memcpy(&d, p, 8);
  return d;
}
}  // namespace

namespace {
// Reads vertices (with normals, colours and the per-vertex "confidence" scalar when present)
// and faces.
TriangleMesh ReadPly(const std::string& path, std::vector<float>* confidence) {
  const std::string bytes = ReadFile(path);
  const size_t end = bytes.find("end_header");
  if (bytes.compare(0, 3, "ply") != 0 || end == std::string::npos) Fail(path, "not a PLY file", "give a PLY point cloud or mesh");
  size_t data = bytes.find('\n', end);
  if (data == std::string::npos) Fail(path, "truncated PLY header", "re-export the file");
  ++data;
  std::istringstream hs(bytes.substr(0, end));
  std::string line, format;
  std::vector<Element> elems;
  while (std::getline(hs, line)) {
    std::istringstream ls(line);
    std::string w;
    ls >> w;
    if (w == "format") ls >> format;
    else if (w == "element") {
      Element e;
      long long c = -1;
      ls >> e.name >> c;
      if (c < 0 || c > (1LL << 33)) Fail(path, "bad element count in PLY header", "re-export the file");
      e.count = size_t(c);
      elems.push_back(e);
    } else if (w == "property") {
      if (elems.empty()) Fail(path, "property before element in PLY header", "re-export the file");
      Property p;
      std::string t;
      ls >> t;
      if (t == "list") { p.is_list = true; ls >> p.list_count_type >> p.type; }
      else p.type = t;
      ls >> p.name;
      if (TypeSize(p.type) == 0 || (p.is_list && TypeSize(p.list_count_type) == 0)) Fail(path, "unknown PLY property type", "re-export the file");
      elems.back().props.push_back(p);
    }
  }
  const bool ascii = format == "ascii";
  if (!ascii && format != "binary_little_endian") Fail(path, "unsupported PLY format '" + format + "'", "save as binary_little_endian or ascii");
  TriangleMesh m;
  size_t pos = data;
  std::istringstream as(ascii ? bytes.substr(data) : std::string());
  for (const auto& e : elems) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    std::map<std::string, int> idx;
    for (int i = 0; i < int(e.props.size()); ++i) idx[e.props[i].name] = i;
    const bool has_n = idx.count("nx") && idx.count("ny") && idx.count("nz");
    const bool has_c = idx.count("red") && idx.count("green") && idx.count("blue");
    const bool has_f = confidence && idx.count("confidence");
    if (is_vertex && !(idx.count("x") && idx.count("y") && idx.count("z"))) Fail(path, "PLY vertices lack x/y/z", "re-export the file");
    // A declared count must fit in the bytes that are left (each row needs at least one byte per
    // property in binary, two characters per value in ASCII): refuse before looping or reserving.
    size_t min_row = 0;
    for (const auto& p : e.props) min_row += ascii ? 2 : (p.is_list ? TypeSize(p.list_count_type) : TypeSize(p.type));
    const size_t left = ascii ? bytes.size() - std::min(bytes.size(), data) : bytes.size() - std::min(bytes.size(), pos);
    if (e.props.empty() && e.count > 0) Fail(path, "PLY element '" + e.name + "' has no properties", "re-export the file");
    if (min_row > 0 && e.count > (left + 1) / min_row) Fail(path, "PLY element '" + e.name + "' declares more rows than the file holds (truncated?)", "re-export the file");
    if (is_vertex) {
      m.vertices.reserve(e.count);
      if (has_n) m.normals.reserve(e.count);
      if (has_c) m.colors.reserve(e.count);
    }
    std::vector<double> vals(e.props.size());
    for (size_t r = 0; r < e.count; ++r) {
      std::vector<int> face;
      for (size_t k = 0; k < e.props.size(); ++k) {
        const auto& p = e.props[k];
        if (p.is_list) {
          double cnt;
          if (ascii) { if (!(as >> cnt)) Fail(path, "truncated PLY data", "re-export the file"); }
          else {
            if (pos + TypeSize(p.list_count_type) > bytes.size()) Fail(path, "truncated PLY data", "re-export the file");
            cnt = ReadBinary(bytes.data() + pos, p.list_count_type);
            pos += TypeSize(p.list_count_type);
          }
          if (!(cnt >= 0 && cnt <= 64)) Fail(path, "bad PLY list length", "re-export the file");
          for (int q = 0; q < int(cnt); ++q) {
            double v;
            if (ascii) { if (!(as >> v)) Fail(path, "truncated PLY data", "re-export the file"); }
            else {
              if (pos + TypeSize(p.type) > bytes.size()) Fail(path, "truncated PLY data", "re-export the file");
              v = ReadBinary(bytes.data() + pos, p.type);
              pos += TypeSize(p.type);
            }
            if (!(v >= 0 && v < 2147483647.0)) Fail(path, "PLY face has an invalid vertex index", "re-export the file");
            face.push_back(int(v));
          }
        } else {
          if (ascii) { if (!(as >> vals[k])) Fail(path, "truncated PLY data", "re-export the file"); }
          else {
            if (pos + TypeSize(p.type) > bytes.size()) Fail(path, "truncated PLY data", "re-export the file");
            vals[k] = ReadBinary(bytes.data() + pos, p.type);
            pos += TypeSize(p.type);
          }
        }
      }
      if (is_vertex) {
        // double -> float beyond the float range is undefined: saturate to infinity instead.
        auto f32 = [](double v) {
          return std::isfinite(v) && std::fabs(v) > double(std::numeric_limits<float>::max()) ? (v > 0 ? 1.f : -1.f) * std::numeric_limits<float>::infinity() : float(v);
        };
        m.vertices.emplace_back(f32(vals[idx["x"]]), f32(vals[idx["y"]]), f32(vals[idx["z"]]));
        if (has_n) m.normals.emplace_back(f32(vals[idx["nx"]]), f32(vals[idx["ny"]]), f32(vals[idx["nz"]]));
        auto u8 = [](double v) { return uint8_t(std::isfinite(v) ? std::clamp(v, 0.0, 255.0) : 0.0); };
        if (has_c) m.colors.push_back({u8(vals[idx["red"]]), u8(vals[idx["green"]]), u8(vals[idx["blue"]])});
        if (has_f) confidence->push_back(f32(vals[idx["confidence"]]));
      } else if (is_face) {
        for (size_t q = 1; q + 1 < face.size(); ++q) m.faces.push_back({face[0], face[q], face[q + 1]});
      }
    }
  }
  for (const auto& f : m.faces)
    for (int v : f)
      if (v < 0 || v >= int(m.vertices.size())) Fail(path, "PLY face index out of range", "re-export the file");
  return m;
}
}  // namespace

TriangleMesh ReadPlyMesh(const std::string& path) { return ReadPly(path, nullptr); }

void WriteObj(const std::string& path, const TriangleMesh& m) {
  std::ostringstream o;
  o << "# written by dage\n";
  const bool c = m.colors.size() == m.vertices.size() && !m.colors.empty();
  for (size_t i = 0; i < m.vertices.size(); ++i) {
    o << "v " << m.vertices[i].x() << ' ' << m.vertices[i].y() << ' ' << m.vertices[i].z();
    if (c) o << ' ' << m.colors[i][0] / 255.0 << ' ' << m.colors[i][1] / 255.0 << ' ' << m.colors[i][2] / 255.0;
    o << '\n';
  }
  for (const auto& f : m.faces) o << "f " << f[0] + 1 << ' ' << f[1] + 1 << ' ' << f[2] + 1 << '\n';
  WriteFileAtomically(path, o.str());
}

PointCloud ReadPlyCloud(const std::string& path) {
  PointCloud c;
  TriangleMesh m = ReadPly(path, &c.confidence);
  c.points = std::move(m.vertices);
  c.normals = std::move(m.normals);
  c.colors = std::move(m.colors);
  return c;
}

}  // namespace dage
