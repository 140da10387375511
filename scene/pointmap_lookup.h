// "Project a world point into a frame and compare depth": the one test behind multi-view
// consistency in fusion, pointmap tracks in export and overlap in refinement.
#pragma once
#include <Eigen/Core>
#include <cmath>
#include <opencv2/core.hpp>

#include "scene/prediction.h"

namespace dage {

// Where a world point (prediction units) falls in a frame's pointmap.
struct PointmapSample {
  Eigen::Vector3d camera_point;  // the point in the frame's camera coordinates
  int u = 0, v = 0;              // nearest pixel of the pointmap
  cv::Vec3f map_point;           // the pointmap there
  float confidence = 0;          // its confidence
};

inline bool ValidMapPoint(const cv::Vec3f& p) { return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]) && p[2] > 0; }

// False when the point is behind the camera or projects outside the pointmap.
inline bool SamplePointmap(const FramePrediction& f, const Eigen::Vector3d& x_world, PointmapSample* s) {
  s->camera_point = f.pose.WorldToCamera(x_world);
  if (s->camera_point.z() <= 0 || !f.intrinsics.InLensField(s->camera_point)) return false;
  const Eigen::Vector2d uv = f.intrinsics.ProjectWithLens(s->camera_point);  // maps are on the frame's own (lens) grid
  s->u = int(std::lround(uv.x()));
  s->v = int(std::lround(uv.y()));
  if (s->u < 0 || s->v < 0 || s->u >= f.points.cols || s->v >= f.points.rows) return false;
  s->map_point = f.points.at<cv::Vec3f>(s->v, s->u);
  s->confidence = f.confidence.at<float>(s->v, s->u);
  return true;
}

// The pointmap holds a valid (and, when asked, confident) point there whose depth is within rel
// (relative) of the projected point's: the frame sees the point, unoccluded.
inline bool PointmapAgrees(const PointmapSample& s, double rel, bool need_confidence) {
  if (!ValidMapPoint(s.map_point) || (need_confidence && !(s.confidence > 0))) return false;
  return std::abs(s.map_point[2] - s.camera_point.z()) <= rel * s.camera_point.z();
}

}  // namespace dage
