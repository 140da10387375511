// What a dataset knows about a set of frames: images, intrinsics, camera-to-world poses, depth
// maps and a reference surface. Every loader fills the parts its format has.
#pragma once
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "scene/camera.h"
#include "scene/point_cloud.h"
#include "scene/pose.h"

namespace dage {

struct GroundTruth {
  std::string source;                       // folder or file it was read from
  std::vector<std::string> names;           // frame names (image file names)
  std::vector<std::string> image_paths;     // absolute or relative image paths, same order
  std::vector<Intrinsics> intrinsics;       // per frame, at the image resolution
  std::vector<Pose> poses;                  // camera-to-world, OpenCV axes
  std::vector<cv::Mat> depth;               // CV_32F z-depth in metres, 0 = invalid; empty if none
  PointCloud surface;                       // reference surface samples (with normals when known)
  TriangleMesh mesh;                        // reference mesh when the dataset has one
  bool metric = true;                       // poses/depth in metres

  size_t size() const { return names.size(); }
  bool HasDepth() const { return !depth.empty(); }
  // Index of a frame by name, or -1.
  int Find(const std::string& name) const {
    for (size_t i = 0; i < names.size(); ++i)
      if (names[i] == name) return int(i);
    return -1;
  }
};

}  // namespace dage
