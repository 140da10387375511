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
    Intrinsics in;
    in.width = int(c.width);
    in.height = int(c.height);
    const ColmapPinhole k = ColmapPinholeOf(c);
    in.fx = k.fx;
    in.fy = k.fy;
    // COLMAP's principal point is in its pixel convention (pixel centres at +0.5).
    in.cx = k.cx - 0.5;
    in.cy = k.cy - 0.5;
    const Eigen::Quaterniond q(im->qvec[0], im->qvec[1], im->qvec[2], im->qvec[3]);
    gt.names.push_back(im->name);
    gt.image_paths.push_back("");
    gt.intrinsics.push_back(in);
    gt.poses.push_back(Pose::FromWorldToCamera(q.normalized().toRotationMatrix(), Eigen::Vector3d(im->tvec[0], im->tvec[1], im->tvec[2])));
  }
  for (const auto& [id, c] : m.cameras)
    if (ColmapDistortionOf(c).Any(1e-9)) gt.distorted_cameras.push_back("camera " + std::to_string(id) + " (" + c.model + ", fx " + std::to_string(ColmapPinholeOf(c).fx) + ")");
  gt.metric = false;
  return Select(gt, sel);
}

}  // namespace dage
