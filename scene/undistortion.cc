#include "scene/undistortion.h"

#include <opencv2/imgproc.hpp>

#include <cmath>

namespace dage {

double MaxLensDisplacementPx(const Intrinsics& in) {
  if (!in.HasDistortion()) return 0;
  const Intrinsics pin = in.Pinhole();
  double worst = 0;
  const int steps = 32;
  for (int k = 0; k <= steps; ++k) {
    const double a = double(k) / steps;
    const double xs[] = {a * (in.width - 1), a * (in.width - 1), 0, double(in.width - 1), a * (in.width - 1), a * (in.width - 1)};
    const double ys[] = {0, double(in.height - 1), a * (in.height - 1), a * (in.height - 1), a * (in.height - 1), (1 - a) * (in.height - 1)};
    for (int s = 0; s < 6; ++s) {
      const Eigen::Vector2d undistorted = pin.Project(in.UnprojectWithLens(xs[s], ys[s]));
      const double d = (undistorted - Eigen::Vector2d(xs[s], ys[s])).norm();
      if (!std::isfinite(d)) return INFINITY;
      worst = std::max(worst, d);
    }
  }
  return worst;
}

namespace {

// cv::remap's lookup for every pixel of a w x h image: where `from` pixel (x, y)'s ray lands in
// `to`'s image.
cv::Mat Remap(const cv::Mat& image, const Intrinsics& from, const Intrinsics& to, int interpolation) {
  cv::Mat map_x(image.size(), CV_32F), map_y(image.size(), CV_32F);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const Eigen::Vector2d p = to.ProjectWithLens(from.UnprojectWithLens(x, y));
      map_x.at<float>(y, x) = float(p.x());
      map_y.at<float>(y, x) = float(p.y());
    }
  cv::Mat out;
  cv::remap(image, out, map_x, map_y, interpolation, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return out;
}

}  // namespace

cv::Mat UndistortImage(const cv::Mat& image, const Intrinsics& lens_at_any_size, int interpolation) {
  // Each pinhole pixel looks up where its ray lands in the image through the lens.
  const Intrinsics lens = lens_at_any_size.At(image.cols, image.rows);
  return Remap(image, lens.Pinhole(), lens, interpolation);
}

cv::Mat ImageThroughLens(const cv::Mat& pinhole_image, const Intrinsics& lens_at_any_size, int interpolation) {
  const Intrinsics lens = lens_at_any_size.At(pinhole_image.cols, pinhole_image.rows);
  return Remap(pinhole_image, lens, lens.Pinhole(), interpolation);
}

void MapsThroughLens(FramePrediction& frame, const Intrinsics& lens_at_any_size) {
  if (frame.points.empty()) {
    frame.intrinsics = lens_at_any_size.At(frame.intrinsics.width, frame.intrinsics.height);
    return;
  }
  const int w = frame.points.cols, h = frame.points.rows;
  const Intrinsics lens = lens_at_any_size.At(w, h);
  const Intrinsics pin = lens.Pinhole();
  cv::Mat points(h, w, CV_32FC3, cv::Scalar::all(NAN)), confidence(h, w, CV_32F, cv::Scalar(0));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector2d p = pin.Project(lens.UnprojectWithLens(x, y));
      if (!p.allFinite()) continue;
      const int u = int(std::lround(p.x())), v = int(std::lround(p.y()));
      if (u < 0 || v < 0 || u >= w || v >= h) continue;
      points.at<cv::Vec3f>(y, x) = frame.points.at<cv::Vec3f>(v, u);
      confidence.at<float>(y, x) = frame.confidence.at<float>(v, u);
    }
  frame.points = points;
  frame.confidence = confidence;
  frame.intrinsics = lens;
}

}  // namespace dage
