#include "stages/core/classical/covariant_features.h"

#include "stages/core/classical/sift_common.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>

extern "C" {
#include <vl/covdet.h>
#include <vl/imopv.h>
#include <vl/sift.h>
}

namespace dage {
namespace {

using CovDetPtr = std::unique_ptr<VlCovDet, void (*)(VlCovDet*)>;

// The patch a descriptor is computed on: (2 * kPatchResolution + 1)^2 samples covering
// kPatchExtent feature-frame units on either side of the centre. SIFT's 4x4 cells of magnif 3
// span 6 units per side; 7.5 leaves room for the Gaussian window's tails (VLFeat's own choice).
constexpr int kPatchResolution = 15;
constexpr int kPatchSide = 2 * kPatchResolution + 1;
constexpr double kPatchExtent = 7.5;
constexpr double kPatchSmoothing = 1.0;

CovDetPtr Detect(const std::vector<float>& image, int width, int height, double peak_threshold, double edge_threshold, bool affine) {
  CovDetPtr det(vl_covdet_new(VL_COVDET_METHOD_DOG), &vl_covdet_delete);
  // First octave at twice the resolution, as Lowe's SIFT and OpenCV's: the smallest blobs of a
  // weakly textured object are often the only ones.
  vl_covdet_set_first_octave(det.get(), -1);
  vl_covdet_set_octave_resolution(det.get(), 3);
  vl_covdet_set_peak_threshold(det.get(), peak_threshold);
  vl_covdet_set_edge_threshold(det.get(), edge_threshold);
  vl_covdet_put_image(det.get(), image.data(), width, height);
  vl_covdet_detect(det.get());
  // Features too close to the border for their patch would be sampled from padding.
  vl_covdet_drop_features_outside(det.get(), 2.0);
  if (affine) vl_covdet_extract_affine_shape(det.get());
  vl_covdet_extract_orientations(det.get());
  return det;
}

}  // namespace

void ExtractCovariantSift(const cv::Mat& gray, const FeatureOptions& opt, std::vector<Eigen::Vector2d>* keypoints, std::vector<float>* sizes,
                          cv::Mat* descriptors, double* threshold_used) {
  const int w = gray.cols, h = gray.rows;
  std::vector<float> image(size_t(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) image[size_t(y) * w + x] = gray.at<uchar>(y, x) / 255.0f;

  // The same adaptive rule as the OpenCV path. OpenCV divides its contrast threshold by the
  // number of scales per octave before comparing DoG values of a [0, 1] image; VLFeat's peak
  // threshold is that quotient.
  CovDetPtr det(nullptr, &vl_covdet_delete);
  *threshold_used = DetectAdaptively(opt, gray.total(), [&](double threshold) {
    det = Detect(image, w, h, threshold / 3.0, opt.edge_threshold, opt.estimate_affine_shape);
    return size_t(vl_covdet_get_num_features(det.get()));
  });

  const int n = int(vl_covdet_get_num_features(det.get()));
  const auto* features = static_cast<const VlCovDetFeature*>(vl_covdet_get_features(det.get()));
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return std::abs(features[a].peakScore) > std::abs(features[b].peakScore); });
  if (int(order.size()) > opt.max_features) order.resize(opt.max_features);

  // Domain-size pooling: the descriptor is the mean of descriptors computed over patches scaled
  // by dsp_num_scales factors between dsp_min_scale and dsp_max_scale (Dong and Soatto 2015).
  const int num_scales = opt.domain_size_pooling ? std::max(1, opt.dsp_num_scales) : 1;
  const double scale_step = num_scales > 1 ? (opt.dsp_max_scale - opt.dsp_min_scale) / (num_scales - 1) : 0;
  // vl_sift_calc_raw_descriptor takes the keypoint's scale in patch samples: one frame unit.
  const double frame_scale_samples = kPatchResolution / kPatchExtent;
  std::unique_ptr<VlSiftFilt, void (*)(VlSiftFilt*)> sift(vl_sift_new(16, 16, 1, 3, 0), &vl_sift_delete);
  vl_sift_set_magnif(sift.get(), 3.0);

  std::vector<float> patch(kPatchSide * kPatchSide), gradient(2 * kPatchSide * kPatchSide), raw(128);
  std::vector<double> pooled(128);
  descriptors->create(int(order.size()), 128, CV_32F);
  keypoints->clear();
  sizes->clear();
  int row = 0;
  for (int k : order) {
    const VlFrameOrientedEllipse& frame = features[k].frame;
    std::fill(pooled.begin(), pooled.end(), 0.0);
    for (int s = 0; s < num_scales; ++s) {
      const double m = opt.domain_size_pooling ? opt.dsp_min_scale + s * scale_step : 1.0;
      VlFrameOrientedEllipse scaled = frame;
      scaled.a11 *= m;
      scaled.a12 *= m;
      scaled.a21 *= m;
      scaled.a22 *= m;
      vl_covdet_extract_patch_for_frame(det.get(), patch.data(), kPatchResolution, kPatchExtent, kPatchSmoothing, scaled);
      vl_imgradient_polar_f(gradient.data(), gradient.data() + 1, 2, 2 * kPatchSide, patch.data(), kPatchSide, kPatchSide, kPatchSide);
      vl_sift_calc_raw_descriptor(sift.get(), gradient.data(), raw.data(), kPatchSide, kPatchSide, kPatchResolution, kPatchResolution,
                                  frame_scale_samples, 0);
      for (int d = 0; d < 128; ++d) pooled[d] += raw[d];
    }
    RootSift(pooled.data(), descriptors->ptr<float>(row++));
    keypoints->emplace_back(frame.x, frame.y);
    // The frame's columns are the ellipse's axes in units of the keypoint's scale; OpenCV's
    // keypoint size is twice that scale.
    sizes->push_back(float(2.0 * std::sqrt(std::abs(double(frame.a11) * frame.a22 - double(frame.a12) * frame.a21))));
  }
}

}  // namespace dage
