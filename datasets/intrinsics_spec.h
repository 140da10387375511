// Known intrinsics as the user gives them: "fx,fy,cx,cy" (pixels, original resolution) or a
// text file holding those four numbers (optionally followed by the width and height).
#pragma once
#include <string>

#include "scene/camera.h"

namespace dage {

// Throws dage::Error naming the value or file and the fix.
Intrinsics ParseIntrinsicsSpec(const std::string& spec);

}  // namespace dage
