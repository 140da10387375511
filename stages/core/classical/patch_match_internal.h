// Types shared by the PatchMatch files (not part of the stage's interface).
#pragma once
#include <Eigen/Core>
#include <vector>

#include "scene/prediction.h"
#include "stages/core/classical/options.h"
#include "stages/core/classical/patch_match.h"

namespace dage {

// A frame's camera at depth-map resolution: K, its inverse, and the world-to-camera R, t.
struct View {
  Eigen::Matrix3d K, Kinv, R;
  Eigen::Vector3d t;
};

inline View MakeView(const FramePrediction& f, const Intrinsics& in) {
  View v;
  v.K = in.K();
  v.Kinv = v.K.inverse();
  v.R = f.pose.RotationWorldToCamera();
  v.t = f.pose.TranslationWorldToCamera();
  return v;
}

// Geometric consistency of frame r: a pixel of its depth map stays when enough other frames'
// depths, projected back, land within a pixel-and-depth tolerance of it. Writes frame r's
// pointmap, confidence and intrinsics (at depth-map resolution), then drops speckles.
void ConsistencyVote(const std::vector<DepthNormalMap>& maps, const std::vector<Intrinsics>& intr, const PatchMatchOptions& opt, int r,
                     Prediction& pred);

}  // namespace dage
