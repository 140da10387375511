// PLY reader and writer (binary little-endian by default, ASCII on request) for point clouds
// with colours, normals and confidence, and for triangle meshes with vertex colours.
// Written here: a PLY header is a few lines and PCL's reader pulls its whole IO stack into every
// target that reads clouds.
#pragma once
#include <string>
#include <vector>

#include "scene/point_cloud.h"

namespace dage {

void WritePly(const std::string& path, const PointCloud& cloud, bool ascii = false);
void WritePly(const std::string& path, const TriangleMesh& mesh, bool ascii = false);
// A cloud with one float scalar per point named `name` (CloudCompare and MeshLab show it as a
// scalar field), binary.
void WritePlyWithScalar(const std::string& path, const PointCloud& cloud, const std::string& name, const std::vector<float>& values);
// Reads vertices (x y z, optional nx ny nz, red green blue, confidence) and faces if any.
TriangleMesh ReadPlyMesh(const std::string& path);
PointCloud ReadPlyCloud(const std::string& path);
// Wavefront OBJ of a mesh (vertex colours as the common "v x y z r g b" extension).
void WriteObj(const std::string& path, const TriangleMesh& mesh);

}  // namespace dage
