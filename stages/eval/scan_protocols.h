// Reconstruction-against-scan scores by the benchmarks' own protocols, on clouds already in the
// scan's frame. Each protocol keeps its published steps (crop, down-sampling, cut-offs) so the
// numbers can stand next to the benchmark's.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "fusion/cloud_ops.h"
#include "scene/point_cloud.h"
#include "stages/eval/dtu_mask.h"
#include "stages/eval/scan_io.h"

namespace dage {

// Distance of every point of `from` to its nearest point of `to` (parallel kd-tree queries).
std::vector<float> NearestDistances(const std::vector<Eigen::Vector3f>& from, const std::vector<Eigen::Vector3f>& to);
// The same against an index already built over the target.
std::vector<float> NearestDistances(const std::vector<Eigen::Vector3f>& from, const NearestNeighbours& to);

// Tanks and Temples (Knapitsch et al. 2017, the toolbox's EvaluateHisto): both clouds cropped,
// voxel-down-sampled at tau / 2; precision = share of reconstruction points closer than tau to
// the scan, recall = share of scan points closer than tau to the reconstruction, F = harmonic
// mean; cumulative curves from 0 to plot_stretch * tau.
struct TanksAndTemplesScore {
  double tau = 0, voxel = 0, precision = 0, recall = 0, fscore = 0;
  std::vector<double> curve_distance, curve_precision, curve_recall;
  PointCloud recon, scan;                          // the down-sampled clouds scored
  std::vector<float> recon_distance, scan_distance;  // per point of each
};
TanksAndTemplesScore ScoreTanksAndTemples(const PointCloud& recon, const PointCloud& scan, const CropVolume* crop, double tau,
                                          double plot_stretch = 5, int curve_samples = 100);

// DTU MVS (Aanaes et al. 2016, BaseEvalMain): both clouds thinned so no two points are closer
// than `spacing` (the benchmark's reducePts); accuracy = mean distance of the reconstruction's
// points inside the observation mask to the scan, completeness = mean distance of the scan's
// points above the ground plane to the reconstruction, distances above max_distance left out of
// both means; overall = their mean.
struct DtuScore {
  double spacing = 0, max_distance = 0, accuracy = 0, completeness = 0, overall = 0;
  size_t recon_points = 0, scan_points = 0;            // after thinning
  size_t recon_points_scored = 0, scan_points_scored = 0;  // in the mask / above the plane, under the cut-off
};
DtuScore ScoreDtu(const PointCloud& recon, const PointCloud& scan, const DtuObservationMask* mask, const Eigen::Vector4d* plane,
                  double spacing, double max_distance);

// Greedy thinning in point order: a point is kept unless a kept point lies within `spacing`.
std::vector<Eigen::Vector3f> ThinToSpacing(const std::vector<Eigen::Vector3f>& pts, double spacing);

// ETH3D-style (Schoeps et al. 2017): at each tolerance, accuracy = share of reconstruction points
// within it of the scan, completeness = share of scan points within it of the reconstruction,
// F1 their harmonic mean. The scan carries no visibility here, so unobserved space is not
// excluded as ETH3D's laser-scan evaluation does.
struct Eth3dScore {
  double tolerance = 0, accuracy = 0, completeness = 0, f1 = 0;
};
std::vector<Eth3dScore> ScoreEth3d(const std::vector<float>& recon_distance, const std::vector<float>& scan_distance,
                                   const std::vector<double>& tolerances);

}  // namespace dage
