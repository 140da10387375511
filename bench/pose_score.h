// Registered poses scored against the truth after a Sim(3) alignment, matched by frame name:
// what the benchmarks that compare reconstructions (ours, COLMAP's) report.
#pragma once
#include <string>
#include <vector>

#include "scene/pose.h"
#include "scene/prediction.h"
#include "stages/eval/metrics.h"

namespace dage::bench {

struct PoseScore {
  int registered = 0;
  double centre_rmse_rel = -1;  // centre RMSE over the scene's scale; -1 with fewer than 3 matched frames
  double rotation_deg = -1;
};

// truth_index(name): the truth's index of a frame name, or -1 when it has none; scale: what the
// centre RMSE is given relative to (a ring's radius, the cameras' spread).
template <class TruthIndex>
PoseScore ScoreByName(const std::vector<std::string>& names, const std::vector<Pose>& est, const std::vector<Pose>& truth, TruthIndex truth_index,
                      double scale) {
  PoseScore s;
  std::vector<Pose> e, g;
  for (size_t i = 0; i < names.size(); ++i) {
    const int k = truth_index(names[i]);
    if (k < 0 || k >= int(truth.size())) continue;
    e.push_back(est[i]);
    g.push_back(truth[k]);
  }
  s.registered = int(e.size());
  if (e.size() >= 3) {
    const TrajectoryMetrics tm = EvaluateTrajectory(e, g, true);
    s.centre_rmse_rel = tm.ate_rmse / scale;
    s.rotation_deg = tm.rotation_error_mean_deg;
  }
  return s;
}

// The registered frames of a prediction, by name and camera-to-world pose.
inline void RegisteredPoses(const Prediction& p, std::vector<std::string>* names, std::vector<Pose>* poses) {
  for (const auto& f : p.frames)
    if (f.registered) {
      names->push_back(f.name);
      poses->push_back(f.pose);
    }
}

}  // namespace dage::bench
