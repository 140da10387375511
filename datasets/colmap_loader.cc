// LoadColmapModel: a COLMAP sparse model as reference poses.
#include <algorithm>
#include <filesystem>

#include "datasets/loaders.h"
#include "export/colmap_model.h"
#include "base/error.h"

namespace dage {

GroundTruth LoadColmapModel(const std::string& dir, const SelectOptions& sel) {
  const ColmapModel m = ReadColmapModel(dir);
  GroundTruth gt;
  gt.source = dir;
  std::vector<const ColmapImage*> ims;
  for (const auto& [id, im] : m.images) ims.push_back(&im);
  std::sort(ims.begin(), ims.end(), [](auto* a, auto* b) { return a->name < b->name; });
  for (const auto* im : ims) {
    const ColmapCamera& c = m.cameras.at(im->camera_id);
    const Intrinsics in = IntrinsicsOfColmapCamera(c);
    const Eigen::Quaterniond q(im->qvec[0], im->qvec[1], im->qvec[2], im->qvec[3]);
    gt.names.push_back(im->name);
    gt.image_paths.push_back("");
    gt.intrinsics.push_back(in);
    gt.poses.push_back(Pose::FromWorldToCamera(q.normalized().toRotationMatrix(), Eigen::Vector3d(im->tvec[0], im->tvec[1], im->tvec[2])));
  }
  gt.metric = false;
  return Select(gt, sel);
}

}  // namespace dage
