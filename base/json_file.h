// JSON files written atomically (reports, manifests).
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "base/atomic_file.h"

namespace dage {
inline void WriteJsonFile(const std::string& path, const nlohmann::json& j) { WriteFileAtomically(path, j.dump(1)); }
}  // namespace dage
