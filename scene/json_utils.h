// JSON helpers for the data model (nlohmann::json).
#pragma once
#include <nlohmann/json.hpp>

#include "scene/camera.h"
#include "scene/pose.h"

namespace dage {

nlohmann::json ToJson(const Intrinsics& in);
Intrinsics IntrinsicsFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const Pose& p);   // row-major 4x4 camera-to-world
Pose PoseFromJson(const nlohmann::json& j);
nlohmann::json ReadJsonFile(const std::string& path);  // error names the file

}  // namespace dage
