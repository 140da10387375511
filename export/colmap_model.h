// COLMAP sparse model (cameras, images, points3D) exactly as COLMAP defines it, with text and
// binary readers/writers. World-to-camera quaternion (qw qx qy qz) and translation; pixel
// convention of COLMAP (centre of the top-left pixel at (0.5, 0.5)).
#pragma once
#include <cmath>
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "scene/camera.h"

namespace dage {

struct ColmapCamera {
  uint32_t id = 0;
  std::string model = "PINHOLE";  // SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV
  uint64_t width = 0, height = 0;
  std::vector<double> params;
};

struct ColmapPoint2D {
  double x = 0, y = 0;
  int64_t point3d_id = -1;  // -1: none (max uint64 in binary files)
};

struct ColmapImage {
  uint32_t id = 0;
  std::array<double, 4> qvec{{1, 0, 0, 0}};  // world-to-camera, w x y z
  std::array<double, 3> tvec{{0, 0, 0}};
  uint32_t camera_id = 0;
  std::string name;
  std::vector<ColmapPoint2D> points2d;
};

struct ColmapTrackElement {
  uint32_t image_id = 0;
  uint32_t point2d_idx = 0;
};

struct ColmapPoint3D {
  uint64_t id = 0;
  std::array<double, 3> xyz{{0, 0, 0}};
  std::array<uint8_t, 3> rgb{{0, 0, 0}};
  double error = 0;
  std::vector<ColmapTrackElement> track;
};

struct ColmapModel {
  std::map<uint32_t, ColmapCamera> cameras;
  std::map<uint32_t, ColmapImage> images;
  std::map<uint64_t, ColmapPoint3D> points;
};

int ColmapModelId(const std::string& name);          // -1 if unknown
std::string ColmapModelName(int id);                 // "" if unknown
int ColmapModelNumParams(const std::string& name);   // -1 if unknown

// Checks counts, model ids, parameter counts, and that every track and 2D point references
// existing images, points and indices. Throws dage::Error naming `where`.
void ValidateColmapModel(const ColmapModel& m, const std::string& where);

void WriteColmapText(const ColmapModel& m, const std::string& dir);
void WriteColmapBinary(const ColmapModel& m, const std::string& dir);
ColmapModel ReadColmapText(const std::string& dir);
// A cameras.txt on its own (a calibrated rig's cameras without images).
std::map<uint32_t, ColmapCamera> ReadColmapCamerasText(const std::string& path);
ColmapModel ReadColmapBinary(const std::string& dir);
// Reads binary if cameras.bin exists, else text.
ColmapModel ReadColmapModel(const std::string& dir);

// Focal lengths and principal point of any supported model (one-focal models repeat f), in
// COLMAP's pixel convention.
struct ColmapPinhole {
  double fx = 0, fy = 0, cx = 0, cy = 0;
};
ColmapPinhole ColmapPinholeOf(const ColmapCamera& c);
// A COLMAP camera as dage's Intrinsics: OpenCV pixel centres, the lens model and coefficients
// kept (SIMPLE_RADIAL, RADIAL, OPENCV). Throws dage::Error for a model dage has no lens for.
Intrinsics IntrinsicsOfColmapCamera(const ColmapCamera& c);
// The parameters of COLMAP `model` (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV) for
// these intrinsics; a lens coefficient the model cannot hold is an error naming --camera-model.
std::vector<double> ColmapParamsOf(const std::string& model, const Intrinsics& k);
// The COLMAP model that holds this camera's lens exactly (PINHOLE without one).
std::string ColmapModelNameOf(const Intrinsics& k);

// Mean reprojection error (pixels) of the model's observations, for checks.
double ColmapMeanReprojectionError(const ColmapModel& m);

}  // namespace dage
