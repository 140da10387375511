// Deterministic procedural scene (a room with walls, floor, ceiling and objects, solid
// multi-scale textures) rendered by ray casting along a camera trajectory, with exact ground truth.
//
// On-disk layout written by WriteSyntheticScene (read back by LoadSynthetic):
//   images/NNNNN.png      8-bit RGB renders
//   depth/NNNNN.npy       float32 z-depth in scene units (metres), H x W, 0 = no surface
//   cameras.json          {"intrinsics": {...}, "frames": [{"name", "image", "depth", "pose_c2w"}], "options": {...}}
//   gt_mesh.ply           the scene surface as triangles (spheres tessellated finely)
//   gt_points.ply         surface samples (with normals) visible from at least one camera
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "datasets/ground_truth.h"

namespace dage {

// kRotation: pure rotation in place (degenerate). kLoop: a walk on a circle (radius
// orbit_radius) looking out at the walls, orbit_arc_deg of it (above 360 it revisits places);
// kFigureEight: a figure eight looking along the way, revisiting each place once per 360 deg.
enum class Trajectory { kOrbit, kForward, kHandheld, kRotation, kLoop, kFigureEight };

struct SyntheticOptions {
  uint32_t seed = 7;
  int num_frames = 12;
  int width = 640;           // pixels
  int height = 480;          // pixels
  double focal = 525.0;      // pixels
  Trajectory trajectory = Trajectory::kOrbit;
  double orbit_radius = 2.4;       // metres, camera distance from the room centre
  double orbit_arc_deg = 100.0;    // degrees of orbit covered by the sequence
  double handheld_jitter = 0.03;   // metres of random camera shake (kHandheld)
  int num_objects = 6;             // boxes and spheres on the floor
  int supersampling = 2;           // rays per pixel side for the colour image
  double surface_sample_spacing = 0.01;  // metres between GT surface samples
  bool occluding_wall = false;     // adds a free-standing wall between cameras and objects (occlusion tests)
  double texture_strength = 1.0;   // contrast of the surface textures: 1 full, 0 flat colour (weak-texture tests)
  // Lens of the camera: COLMAP's model and coefficients (k1 | k1 k2 | k1 k2 p1 p2), rendered
  // exactly (each pixel's ray through the inverted lens).
  DistortionModel distortion = DistortionModel::kNone;
  std::vector<double> distortion_params;
  // A second camera (another size, focal and lens of the same model) takes every k-th frame
  // (0: one camera).
  int second_camera_every = 0;
  int second_width = 480, second_height = 360;   // pixels
  double second_focal = 360.0;                   // pixels
  std::vector<double> second_distortion_params;  // same model as the first camera
};

// A scene primitive in world coordinates (world: x right, y down, z forward; floor at y = +1.2).
struct Primitive {
  enum Kind { kBox, kSphere } kind = kBox;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d half = Eigen::Vector3d::Ones();   // box half extents (or radius in x for spheres)
  double yaw = 0.0;                                  // box rotation about y, radians
  bool inside = false;                               // the room: rays hit the box from inside
  int texture = 0;
};

struct SyntheticScene {
  SyntheticOptions options;
  std::vector<Primitive> primitives;
  Intrinsics intrinsics;                 // the first camera
  std::vector<Intrinsics> frame_intrinsics;  // per frame (the second camera's frames differ)
  std::vector<Pose> poses;
  std::vector<cv::Mat> images;  // CV_8UC3 RGB
  std::vector<cv::Mat> depth;   // CV_32F z-depth
  TriangleMesh mesh;
  PointCloud surface;
  double Extent() const;        // diagonal of the room's bounding box, metres
};

SyntheticScene GenerateSyntheticScene(const SyntheticOptions& options);
// A handheld walk once around the whole room at 256x192: collections of hundreds of frames for
// matching and retrieval (few surface samples: the scene's reference surface is not the point).
SyntheticOptions RoomWalk(int num_frames);
// A long sequence at 128x96: laps of kLoop (arc_deg of the circle: 1080 is three laps, 270 never
// comes back), few surface samples, for chunked reconstruction and loop closure.
SyntheticOptions LongLoop(int num_frames, double arc_deg, Trajectory trajectory = Trajectory::kLoop);
void WriteSyntheticScene(const SyntheticScene& scene, const std::string& dir);
// with_depth false: no depth maps (each is depth/<image stem>.npy, for reading one at a time).
GroundTruth LoadSynthetic(const std::string& dir, bool with_depth = true);
Trajectory ParseTrajectory(const std::string& s);

// Ray cast against the scene: distance along the (unit) ray, or +inf; normal at the hit.
double CastRay(const std::vector<Primitive>& prims, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
               Eigen::Vector3d* normal, int* hit_index);

}  // namespace dage
