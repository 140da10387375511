#include "stages/core/classical/features.h"

#include "stages/core/classical/covariant_features.h"

#include <algorithm>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace dage {

ImageFeatures ExtractFeatures(const cv::Mat& rgb, const FeatureOptions& opt) {
  cv::Mat gray;
  cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
  double s = 1.0;
  const int side = std::max(gray.cols, gray.rows);
  if (side > opt.max_image_size) {
    s = double(opt.max_image_size) / side;
    cv::resize(gray, gray, cv::Size(), s, s, cv::INTER_AREA);
  }
  if (opt.estimate_affine_shape || opt.domain_size_pooling) {
    ImageFeatures f;
    std::vector<Eigen::Vector2d> kps;
    std::vector<float> sizes;
    ExtractCovariantSift(gray, opt, &kps, &sizes, &f.descriptors, &f.contrast_threshold);
    for (size_t k = 0; k < kps.size(); ++k) {
      // VLFeat's frames use OpenCV's pixel convention; only the downscale is undone.
      const double x = (kps[k].x() + 0.5) / s - 0.5, y = (kps[k].y() + 0.5) / s - 0.5;
      f.keypoints.emplace_back(x, y);
      f.scales.push_back(sizes[k] / float(s));
      const int xi = std::clamp(int(std::lround(x)), 0, rgb.cols - 1), yi = std::clamp(int(std::lround(y)), 0, rgb.rows - 1);
      f.colors.push_back(rgb.at<cv::Vec3b>(yi, xi));
    }
    return f;
  }
  // Ask for more than needed, then keep the strongest: OpenCV's nfeatures cut happens before
  // duplicate orientations are added.
  // Adaptive detection: the contrast threshold is absolute (intensity units), so a dark or
  // low-contrast image (machine-vision grey, a matte object) yields few keypoints at the default.
  // It is halved until min_features_per_megapixel are found or min_contrast_threshold is reached.
  // The target grows with the image area (a 640x480 image needs fewer than a 12 MP one).
  const double target = std::min(opt.min_features_per_megapixel * gray.total() * 1e-6, 0.5 * opt.max_features);
  double threshold = opt.contrast_threshold;
  std::vector<cv::KeyPoint> kps;
  cv::Ptr<cv::SIFT> sift;
  for (;;) {
    sift = cv::SIFT::create(0, 3, threshold, opt.edge_threshold, 1.6);
    kps.clear();
    sift->detect(gray, kps);
    if (double(kps.size()) >= target || threshold * 0.5 < opt.min_contrast_threshold * (1 - 1e-9)) break;
    threshold *= 0.5;
  }
  cv::Mat desc;
  if (int(kps.size()) > opt.max_features) {
    std::stable_sort(kps.begin(), kps.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    kps.resize(opt.max_features);
  }
  sift->compute(gray, kps, desc);
  ImageFeatures f;
  f.contrast_threshold = threshold;
  f.descriptors.create(desc.rows, 128, CV_32F);
  for (int i = 0; i < desc.rows; ++i) {
    const float* src = desc.ptr<float>(i);
    float* dst = f.descriptors.ptr<float>(i);
    double l1 = 0;
    for (int k = 0; k < 128; ++k) l1 += std::abs(src[k]);
    l1 = std::max(l1, 1e-12);
    for (int k = 0; k < 128; ++k) dst[k] = float(std::sqrt(std::abs(src[k]) / l1));
  }
  f.keypoints.reserve(kps.size());
  for (const auto& k : kps) {
    // OpenCV's SIFT (4.6, and later without enable_precise_upscale) builds its first octave by
    // doubling the image with a half-pixel-centred bilinear resize but maps positions back by a
    // plain factor 0.5, so every keypoint lands kOpenCvSiftOffsetPx too far right and down (the
    // flip test ClassicalFeatures.* in tests/classical_test measures it). Uncorrected it acts as
    // a principal-point error that bundle adjustment absorbs by tilting every camera. Then undo
    // the INTER_AREA downscale in the same pixel-centre convention.
    const double xs = k.pt.x - kOpenCvSiftOffsetPx, ys = k.pt.y - kOpenCvSiftOffsetPx;
    const double x = (xs + 0.5) / s - 0.5, y = (ys + 0.5) / s - 0.5;
    f.keypoints.emplace_back(x, y);
    f.scales.push_back(k.size / float(s));
    const int xi = std::clamp(int(std::lround(x)), 0, rgb.cols - 1), yi = std::clamp(int(std::lround(y)), 0, rgb.rows - 1);
    f.colors.push_back(rgb.at<cv::Vec3b>(yi, xi));
  }
  return f;
}

}  // namespace dage
