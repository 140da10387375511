#include "datasets/intrinsics_spec.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "base/error.h"

namespace dage {
namespace fs = std::filesystem;

Intrinsics ParseIntrinsicsSpec(const std::string& spec) {
  std::string text = spec;
  const std::string fix = "give --intrinsics fx,fy,cx,cy or a text file holding those four numbers";
  if (spec.find(',') == std::string::npos) {
    std::error_code ec;
    if (fs::is_directory(spec, ec)) Fail(spec, "is a folder, not an intrinsics file", fix);
    std::ifstream f(spec);
    if (!f) Fail(spec, "cannot open intrinsics file", fix);
    text.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  for (char& c : text)
    if (c == ',') c = ' ';
  std::istringstream is(text);
  Intrinsics in;
  if (!(is >> in.fx >> in.fy >> in.cx >> in.cy)) Fail(spec, "needs four numbers fx fy cx cy", fix);
  if (!(in.fx > 0) || !(in.fy > 0)) Fail(spec, "has a non-positive focal length", "focal lengths must be positive");
  int w = 0, h = 0;
  if (is >> w >> h && w > 0 && h > 0) {
    in.width = w;
    in.height = h;
  } else {
    in.width = in.height = 0;  // at the frames' own resolution
  }
  return in;
}

}  // namespace dage
