#include "stages/eval/dtu_mask.h"

#include <matio.h>

#include <cmath>
#include <memory>

#include "base/error.h"

namespace dage {
namespace {

struct MatFile {
  mat_t* f = nullptr;
  ~MatFile() { if (f) Mat_Close(f); }
};
struct MatVarDeleter {
  void operator()(matvar_t* v) const { Mat_VarFree(v); }
};
using MatVar = std::unique_ptr<matvar_t, MatVarDeleter>;

MatVar ReadVar(mat_t* f, const std::string& path, const char* name) {
  MatVar v(Mat_VarRead(f, name));
  if (!v) Fail(path, std::string("has no variable ") + name, "give the benchmark's ObsMask / Plane .mat file");
  return v;
}

// Numeric values of a real variable as doubles, whatever its MATLAB class.
std::vector<double> AsDoubles(const matvar_t* v, const std::string& path) {
  if (v->isComplex) Fail(path, std::string("variable ") + v->name + " is complex", "give the benchmark's file");
  size_t n = 1;
  for (int d = 0; d < v->rank; ++d) n *= v->dims[d];
  std::vector<double> out(n);
  auto copy = [&](auto* p) { for (size_t i = 0; i < n; ++i) out[i] = double(p[i]); };
  switch (v->data_type) {
    case MAT_T_DOUBLE: copy(static_cast<const double*>(v->data)); break;
    case MAT_T_SINGLE: copy(static_cast<const float*>(v->data)); break;
    case MAT_T_UINT8: copy(static_cast<const uint8_t*>(v->data)); break;
    case MAT_T_INT8: copy(static_cast<const int8_t*>(v->data)); break;
    case MAT_T_UINT16: copy(static_cast<const uint16_t*>(v->data)); break;
    case MAT_T_INT32: copy(static_cast<const int32_t*>(v->data)); break;
    default: Fail(path, std::string("variable ") + v->name + " has an unsupported type", "give the benchmark's file");
  }
  return out;
}

mat_t* Open(const std::string& path) {
  mat_t* f = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
  if (!f) Fail(path, "is not a readable MATLAB file", "give the benchmark's .mat file");
  return f;
}

void WriteVar(mat_t* f, const char* name, matio_classes cls, matio_types type, int rank, size_t* dims, void* data, const std::string& path) {
  MatVar v(Mat_VarCreate(name, cls, type, rank, dims, data, MAT_F_DONT_COPY_DATA));
  if (!v || Mat_VarWrite(f, v.get(), MAT_COMPRESSION_ZLIB) != 0) Fail(path, "cannot be written", "check the folder");
}

}  // namespace

bool DtuObservationMask::Observed(const Eigen::Vector3f& p) const {
  long idx[3];
  for (int a = 0; a < 3; ++a) {
    idx[a] = std::lround((double(p(a)) - bb_min(a)) / resolution);
    if (idx[a] < 0 || idx[a] >= dims[a]) return false;
  }
  return observed[size_t(idx[0]) + size_t(dims[0]) * (size_t(idx[1]) + size_t(dims[1]) * size_t(idx[2]))] != 0;
}

DtuObservationMask ReadDtuObservationMask(const std::string& path) {
  MatFile file{Open(path)};
  DtuObservationMask m;
  const MatVar mask = ReadVar(file.f, path, "ObsMask");
  if (mask->rank != 3) Fail(path, "ObsMask is not a 3-D array", "give the benchmark's ObsMask file");
  for (int a = 0; a < 3; ++a) m.dims[a] = int(mask->dims[a]);
  const std::vector<double> v = AsDoubles(mask.get(), path);
  m.observed.resize(v.size());
  for (size_t i = 0; i < v.size(); ++i) m.observed[i] = v[i] != 0;
  const std::vector<double> bb = AsDoubles(ReadVar(file.f, path, "BB").get(), path);
  if (bb.size() != 6) Fail(path, "BB is not 2 x 3", "give the benchmark's ObsMask file");
  for (int a = 0; a < 3; ++a) m.bb_min(a) = bb[a * 2];  // column-major 2 x 3: row 0 is the minimum
  const std::vector<double> res = AsDoubles(ReadVar(file.f, path, "Res").get(), path);
  if (res.size() != 1 || !(res[0] > 0)) Fail(path, "Res is not one positive number", "give the benchmark's ObsMask file");
  m.resolution = res[0];
  return m;
}

Eigen::Vector4d ReadDtuPlane(const std::string& path) {
  MatFile file{Open(path)};
  const std::vector<double> p = AsDoubles(ReadVar(file.f, path, "P").get(), path);
  if (p.size() != 4) Fail(path, "P does not hold 4 numbers", "give the benchmark's Plane file");
  return {p[0], p[1], p[2], p[3]};
}

void WriteDtuObservationMask(const std::string& path, const DtuObservationMask& m) {
  mat_t* f = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
  if (!f) Fail(path, "cannot be created", "check the folder");
  MatFile file{f};
  std::vector<uint8_t> obs = m.observed;
  size_t dims[3] = {size_t(m.dims[0]), size_t(m.dims[1]), size_t(m.dims[2])};
  WriteVar(f, "ObsMask", MAT_C_UINT8, MAT_T_UINT8, 3, dims, obs.data(), path);
  double bb[6];
  for (int a = 0; a < 3; ++a) {
    bb[a * 2] = m.bb_min(a);
    bb[a * 2 + 1] = m.bb_min(a) + m.resolution * (m.dims[a] - 1);
  }
  size_t bdims[2] = {2, 3};
  WriteVar(f, "BB", MAT_C_DOUBLE, MAT_T_DOUBLE, 2, bdims, bb, path);
  double res = m.resolution;
  size_t rdims[2] = {1, 1};
  WriteVar(f, "Res", MAT_C_DOUBLE, MAT_T_DOUBLE, 2, rdims, &res, path);
}

void WriteDtuPlane(const std::string& path, const Eigen::Vector4d& plane) {
  mat_t* f = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
  if (!f) Fail(path, "cannot be created", "check the folder");
  MatFile file{f};
  double p[4] = {plane(0), plane(1), plane(2), plane(3)};
  size_t dims[2] = {4, 1};
  WriteVar(f, "P", MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, p, path);
}

}  // namespace dage
