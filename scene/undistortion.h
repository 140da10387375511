// Resampling between a camera's image through its lens and the ideal pinhole image of the same
// camera (same size, focal and principal point, lens removed), as COLMAP's image_undistorter
// does for its dense workspace. Pixels whose ray leaves the other image are left empty.
#pragma once
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>  // the interpolation flags callers pass

#include "scene/camera.h"
#include "scene/prediction.h"

namespace dage {

// Largest distance (pixels) the lens moves a pixel of the image, sampled along the border and
// the diagonals (where radial and tangential terms are largest for real lenses).
double MaxLensDisplacementPx(const Intrinsics& in);

// The pinhole image of `image` (any type), which is seen through `lens` (at the image's size).
// interpolation: cv::INTER_LINEAR for photos, cv::INTER_NEAREST for depth and other maps.
cv::Mat UndistortImage(const cv::Mat& image, const Intrinsics& lens, int interpolation);

// The reverse: the image the camera would take through `lens`, from its pinhole image (lens
// distortion applied to an undistorted photo; test collections with a known lens).
cv::Mat ImageThroughLens(const cv::Mat& pinhole_image, const Intrinsics& lens, int interpolation);

// The reverse for a prediction's maps: points and confidence computed on the pinhole grid are
// moved onto the grid of the image through the lens (nearest pixel, so every value stays one
// the core computed); intrinsics become `lens` at the maps' resolution.
void MapsThroughLens(FramePrediction& frame, const Intrinsics& lens);

}  // namespace dage
