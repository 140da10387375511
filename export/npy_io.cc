#include "export/npy_io.h"

#include <cstring>
#include <fstream>
#include <sstream>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {

size_t NpyArray::NumElements() const {
  size_t n = 1;
  for (auto s : shape) n *= size_t(s);
  return n;
}

size_t NpyArray::ItemSize() const {
  if (dtype == "<f4" || dtype == "<i4") return 4;
  if (dtype == "<f8" || dtype == "<i8") return 8;
  if (dtype == "|u1") return 1;
  return 0;
}

void WriteNpy(const std::string& path, const NpyArray& a) {
  std::ostringstream hdr;
  hdr << "{'descr': '" << a.dtype << "', 'fortran_order': False, 'shape': (";
  for (size_t i = 0; i < a.shape.size(); ++i) hdr << a.shape[i] << (a.shape.size() == 1 ? "," : (i + 1 < a.shape.size() ? ", " : ""));
  hdr << "), }";
  std::string h = hdr.str();
  const size_t total = 10 + h.size() + 1;
  h.append((64 - total % 64) % 64, ' ');
  h.push_back('\n');
  std::string out("\x93NUMPY\x01\x00", 8);
  const uint16_t len = uint16_t(h.size());
  out.push_back(char(len & 0xff));
  out.push_back(char(len >> 8));
  out += h;
  out.append(a.data.data(), a.data.size());
  WriteFileAtomically(path, out);
}

NpyArray ReadNpy(const std::string& path) { return ParseNpy(ReadFile(path), path); }

NpyArray ParseNpy(const std::string& bytes, const std::string& path) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) Fail(path, "not a .npy file", "re-run the stage that wrote it");
  const int major = (unsigned char)bytes[6];
  size_t hlen, hstart;
  if (major == 1) {
    hlen = (unsigned char)bytes[8] | ((unsigned char)bytes[9] << 8);
    hstart = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) Fail(path, "truncated .npy header", "re-run the stage that wrote it");
    uint32_t l;
    std::memcpy(&l, bytes.data() + 8, 4);
    hlen = l;
    hstart = 12;
  } else {
    Fail(path, "unsupported .npy version", "save with numpy format version 1");
  }
  if (hstart + hlen > bytes.size()) Fail(path, "truncated .npy header", "re-run the stage that wrote it");
  const std::string h = bytes.substr(hstart, hlen);
  NpyArray a;
  auto descr = h.find("'descr':");
  if (descr == std::string::npos) Fail(path, "npy header lacks descr", "re-run the stage that wrote it");
  auto q1 = h.find('\'', descr + 8);
  auto q2 = q1 == std::string::npos ? q1 : h.find('\'', q1 + 1);
  if (q2 == std::string::npos) Fail(path, "bad npy descr", "re-run the stage that wrote it");
  a.dtype = h.substr(q1 + 1, q2 - q1 - 1);
  if (a.ItemSize() == 0) Fail(path, "unsupported npy dtype " + a.dtype, "use float32, float64, int32, int64 or uint8");
  if (h.find("'fortran_order': True") != std::string::npos) Fail(path, "Fortran-order npy is not supported", "save a C-contiguous array");
  auto sp = h.find("'shape':");
  auto lp = sp == std::string::npos ? sp : h.find('(', sp);
  auto rp = lp == std::string::npos ? lp : h.find(')', lp);
  if (rp == std::string::npos) Fail(path, "npy header lacks shape", "re-run the stage that wrote it");
  std::string dims = h.substr(lp + 1, rp - lp - 1);
  std::stringstream ss(dims);
  std::string tok;
  while (std::getline(ss, tok, ',')) {
    size_t b = tok.find_first_not_of(" ");
    if (b == std::string::npos) continue;
    long long v = 0;
    try { v = std::stoll(tok.substr(b)); } catch (...) { Fail(path, "bad npy shape", "re-run the stage that wrote it"); }
    if (v < 0 || v > (1LL << 40)) Fail(path, "bad npy shape", "re-run the stage that wrote it");
    a.shape.push_back(v);
  }
  const size_t need = a.NumElements() * a.ItemSize();
  if (hstart + hlen + need != bytes.size())
    Fail(path, "npy data size does not match its header (truncated?)", "re-run the stage that wrote it");
  a.data.assign(bytes.begin() + hstart + hlen, bytes.end());
  return a;
}

void WriteMatNpy(const std::string& path, const cv::Mat& m_in) {
  cv::Mat m = m_in.isContinuous() ? m_in : m_in.clone();
  NpyArray a;
  switch (m.depth()) {
    case CV_32F: a.dtype = "<f4"; break;
    case CV_64F: a.dtype = "<f8"; break;
    case CV_32S: a.dtype = "<i4"; break;
    case CV_8U: a.dtype = "|u1"; break;
    default: Fail(path, "unsupported matrix depth for npy", "report this as a bug");
  }
  a.shape = {m.rows, m.cols};
  if (m.channels() > 1) a.shape.push_back(m.channels());
  const size_t n = m.total() * m.elemSize();
  a.data.assign(reinterpret_cast<const char*>(m.data), reinterpret_cast<const char*>(m.data) + n);
  WriteNpy(path, a);
}

cv::Mat ReadMatNpy(const std::string& path) {
  NpyArray a = ReadNpy(path);
  if (a.shape.size() < 2 || a.shape.size() > 3) Fail(path, "expected a 2-D or 3-D array", "re-run the stage that wrote it");
  const int ch = a.shape.size() == 3 ? int(a.shape[2]) : 1;
  if (ch < 1 || ch > 4) Fail(path, "expected 1 to 4 channels", "re-run the stage that wrote it");
  int depth = a.dtype == "<f4" ? CV_32F : a.dtype == "<f8" ? CV_64F : a.dtype == "<i4" ? CV_32S : a.dtype == "|u1" ? CV_8U : -1;
  if (depth < 0) Fail(path, "unsupported dtype " + a.dtype + " for an image map", "re-run the stage that wrote it");
  cv::Mat m(int(a.shape[0]), int(a.shape[1]), CV_MAKETYPE(depth, ch));
  std::memcpy(m.data, a.data.data(), a.data.size());
  return m;
}

}  // namespace dage
