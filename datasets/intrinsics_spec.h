// Known intrinsics as the user gives them (--intrinsics):
//   "fx,fy,cx,cy"                  one camera for every frame (pixels, original resolution);
//   a text file of those numbers   the same, optionally followed by the width and height;
//   a rig file                     one line per image: "NAME fx fy cx cy [width height]" (NAME is
//                                  the image file name or its stem; '#' starts a comment);
//   a dataset folder               any layout --gt reads (a COLMAP model, a Robovision capture,
//                                  DTU, ...): its per-image intrinsics, its poses ignored.
#pragma once
#include <map>
#include <optional>
#include <string>

#include "datasets/ground_truth.h"
#include "scene/camera.h"

namespace dage {

struct KnownIntrinsics {
  std::optional<Intrinsics> shared;          // one camera for all frames
  std::map<std::string, Intrinsics> by_name; // per image, by file name and by stem
  bool PerImage() const { return !shared; }
  static KnownIntrinsics Shared(const Intrinsics& in) {
    KnownIntrinsics k;
    k.shared = in;
    return k;
  }
  // The frame's intrinsics at (w, h), or nullopt when the spec has none for it.
  std::optional<Intrinsics> For(const std::string& frame_name, int w, int h) const;
};

// Throws dage::Error naming the value or file and the fix.
KnownIntrinsics ParseKnownIntrinsics(const std::string& spec);
// The per-image intrinsics of a dataset already loaded (spec names it in errors), lens
// distortion included.
KnownIntrinsics KnownIntrinsicsOf(const GroundTruth& gt, const std::string& spec);
// The single-camera forms only (fails on a rig file or folder).
Intrinsics ParseIntrinsicsSpec(const std::string& spec);

}  // namespace dage
