// Reads and writes a Prediction as a folder: prediction.json (cameras, poses, scale, file names),
// one <index>.points.npy (H x W x 3 float32) and <index>.conf.npy (H x W float32) per frame,
// and sparse/ (keypoints, points, tracks as .npy) when the core has tracks.
#pragma once
#include <string>

#include "scene/prediction.h"

namespace dage {

// reference_maps: frames' pointmaps are not copied; prediction.json names the files they were
// read from (relative paths), for a stage that changes only poses.
void WritePrediction(const std::string& dir, const Prediction& p, bool reference_maps = false);
// Validates everything it reads: finite poses and scale, map sizes matching the intrinsics,
// no inf, NaN only where the confidence is 0.
Prediction ReadPrediction(const std::string& dir);

}  // namespace dage
