#include "stages/core/classical/features.h"

#include "stages/core/classical/covariant_features.h"
#include "stages/core/classical/sift_common.h"

#include <algorithm>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace dage {

namespace {

// Keypoints found at the extraction size (OpenCV's pixel convention, size in pixels) back at the
// original resolution, undoing the INTER_AREA downscale by s in the same pixel-centre
// convention, with the colour under each.
void AddKeypoint(const cv::Mat& rgb, double s, double x_ext, double y_ext, float size_ext, ImageFeatures* f) {
  const double x = (x_ext + 0.5) / s - 0.5, y = (y_ext + 0.5) / s - 0.5;
  f->keypoints.emplace_back(x, y);
  f->scales.push_back(size_ext / float(s));
  const int xi = std::clamp(int(std::lround(x)), 0, rgb.cols - 1), yi = std::clamp(int(std::lround(y)), 0, rgb.rows - 1);
  f->colors.push_back(rgb.at<cv::Vec3b>(yi, xi));
}

}  // namespace

ImageFeatures ExtractFeatures(const cv::Mat& rgb, const FeatureOptions& opt) {
  cv::Mat gray;
  cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
  double s = 1.0;
  const int side = std::max(gray.cols, gray.rows);
  if (side > opt.max_image_size) {
    s = double(opt.max_image_size) / side;
    cv::resize(gray, gray, cv::Size(), s, s, cv::INTER_AREA);
  }
  ImageFeatures f;
  if (opt.estimate_affine_shape || opt.domain_size_pooling) {
    std::vector<Eigen::Vector2d> kps;
    std::vector<float> sizes;
    ExtractCovariantSift(gray, opt, &kps, &sizes, &f.descriptors, &f.contrast_threshold);
    // VLFeat's frames use OpenCV's pixel convention: only the downscale is undone.
    for (size_t k = 0; k < kps.size(); ++k) AddKeypoint(rgb, s, kps[k].x(), kps[k].y(), sizes[k], &f);
    return f;
  }
  // Ask for more than needed, then keep the strongest: OpenCV's nfeatures cut happens before
  // duplicate orientations are added.
  std::vector<cv::KeyPoint> kps;
  cv::Ptr<cv::SIFT> sift;
  f.contrast_threshold = DetectAdaptively(opt, gray.total(), [&](double threshold) {
    sift = cv::SIFT::create(0, 3, threshold, opt.edge_threshold, 1.6);
    kps.clear();
    sift->detect(gray, kps);
    return kps.size();
  });
  cv::Mat desc;
  if (int(kps.size()) > opt.max_features) {
    std::stable_sort(kps.begin(), kps.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    kps.resize(opt.max_features);
  }
  sift->compute(gray, kps, desc);
  f.descriptors.create(desc.rows, 128, CV_32F);
  for (int i = 0; i < desc.rows; ++i) RootSift(desc.ptr<float>(i), f.descriptors.ptr<float>(i));
  f.keypoints.reserve(kps.size());
  // OpenCV's SIFT (4.6, and later without enable_precise_upscale) builds its first octave by
  // doubling the image with a half-pixel-centred bilinear resize but maps positions back by a
  // plain factor 0.5, so every keypoint lands kOpenCvSiftOffsetPx too far right and down (the
  // flip test ClassicalFeatures.* in tests/classical_test measures it). Uncorrected it acts as
  // a principal-point error that bundle adjustment absorbs by tilting every camera.
  for (const auto& k : kps) AddKeypoint(rgb, s, k.pt.x - kOpenCvSiftOffsetPx, k.pt.y - kOpenCvSiftOffsetPx, k.size, &f);
  return f;
}

}  // namespace dage
