// glTF binary (.glb) of a cloud (points) or mesh (triangles) plus camera frusta (lines).
#pragma once
#include <string>

#include "scene/point_cloud.h"
#include "scene/prediction.h"

namespace dage {
void WriteGlb(const std::string& path, const PointCloud* cloud, const TriangleMesh* mesh, const Prediction& pred);
}
