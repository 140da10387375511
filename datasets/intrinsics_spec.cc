#include "datasets/intrinsics_spec.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "base/error.h"
#include "datasets/loaders.h"
#include "export/colmap_model.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

const char* kFix = "give --intrinsics fx,fy,cx,cy, a file of those four numbers, a rig file of 'NAME fx fy cx cy' lines, or a dataset folder";

void CheckFocal(const Intrinsics& in, const std::string& where) {
  if (!(in.fx > 0) || !(in.fy > 0) || !std::isfinite(in.cx) || !std::isfinite(in.cy))
    Fail(where, "has a non-positive focal length or a non-finite principal point", "focal lengths must be positive");
}

// Four numbers (and optionally the size) from text; false if the text does not start with a number.
bool ParseNumbers(std::string text, const std::string& where, Intrinsics* in) {
  for (char& c : text)
    if (c == ',') c = ' ';
  std::istringstream is(text);
  std::string first;
  if (!(is >> first)) return false;
  // A rig file's first token is an image name (which may start with digits, "0001.png").
  char* end = nullptr;
  in->fx = std::strtod(first.c_str(), &end);
  if (end != first.c_str() + first.size()) return false;
  if (!(is >> in->fy >> in->cx >> in->cy)) Fail(where, "needs four numbers fx fy cx cy", kFix);
  CheckFocal(*in, where);
  int w = 0, h = 0;
  if (is >> w >> h && w > 0 && h > 0) {
    in->width = w;
    in->height = h;
  } else {
    in->width = in->height = 0;  // at the frames' own resolution
  }
  return true;
}

void AddName(KnownIntrinsics* k, const std::string& name, const Intrinsics& in) {
  k->by_name[name] = in;
  const std::string stem = fs::path(name).stem().string();
  if (!stem.empty() && !k->by_name.count(stem)) k->by_name[stem] = in;
}

KnownIntrinsics ParseRigFile(const std::string& text, const std::string& path) {
  KnownIntrinsics k;
  std::istringstream lines(text);
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    ++n;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream is(line);
    std::string name;
    if (!(is >> name)) continue;
    std::string rest((std::istreambuf_iterator<char>(is)), std::istreambuf_iterator<char>());
    Intrinsics in;
    const std::string where = path + ":" + std::to_string(n);
    if (!ParseNumbers(rest, where, &in)) Fail(where, "needs 'NAME fx fy cx cy [width height]'", kFix);
    AddName(&k, name, in);
  }
  if (k.by_name.empty()) Fail(path, "holds no intrinsics", kFix);
  return k;
}

}  // namespace

std::optional<Intrinsics> KnownIntrinsics::For(const std::string& frame_name, int w, int h) const {
  if (shared) return shared->At(w, h);
  for (const std::string& key : {frame_name, fs::path(frame_name).filename().string(), fs::path(frame_name).stem().string()}) {
    const auto it = by_name.find(key);
    if (it != by_name.end()) return it->second.At(w, h);
  }
  return std::nullopt;
}

KnownIntrinsics KnownIntrinsicsOf(const GroundTruth& gt, const std::string& spec) {
  if (gt.intrinsics.size() != gt.names.size() || gt.names.empty()) Fail(spec, "has no per-image intrinsics", kFix);
  KnownIntrinsics k;
  for (size_t i = 0; i < gt.size(); ++i) {
    CheckFocal(gt.intrinsics[i], spec + " (" + gt.names[i] + ")");
    AddName(&k, gt.names[i], gt.intrinsics[i]);
  }
  return k;
}

KnownIntrinsics ParseKnownIntrinsics(const std::string& spec) {
  KnownIntrinsics k;
  Intrinsics in;
  std::error_code ec;
  if (spec.find(',') != std::string::npos && !fs::exists(spec, ec)) {
    if (!ParseNumbers(spec, spec, &in)) Fail(spec, "needs four numbers fx,fy,cx,cy", kFix);
    k.shared = in;
    return k;
  }
  if (fs::is_directory(spec, ec)) {
    SelectOptions sel;
    sel.with_depth = false;  // only the intrinsics are wanted (the check and the run both parse the spec)
    return KnownIntrinsicsOf(LoadGroundTruth(spec, sel), spec);
  }
  if (fs::path(spec).filename() == "cameras.txt") {
    // COLMAP's cameras.txt alone: one camera for every frame (lens included). Which image uses
    // which of several cameras is in images.txt: then the model folder is needed.
    const auto cameras = ReadColmapCamerasText(spec);
    if (cameras.size() != 1)
      Fail(spec, "holds " + std::to_string(cameras.size()) + " cameras and no images.txt to say which image uses which",
           "give the model folder (cameras.txt with images.txt) as --intrinsics");
    k.shared = IntrinsicsOfColmapCamera(cameras.begin()->second);
    CheckFocal(*k.shared, spec);
    return k;
  }
  std::ifstream f(spec);
  if (!f) Fail(spec, "cannot open intrinsics file", kFix);
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (ParseNumbers(text, spec, &in)) {
    k.shared = in;
    return k;
  }
  return ParseRigFile(text, spec);
}

Intrinsics ParseIntrinsicsSpec(const std::string& spec) {
  const KnownIntrinsics k = ParseKnownIntrinsics(spec);
  if (!k.shared) Fail(spec, "gives per-image intrinsics, where one camera is needed", "give fx,fy,cx,cy");
  return *k.shared;
}

}  // namespace dage
