// Checks a finished sparse model before it is handed on as good: every registered camera sees
// its points in front of it, the reprojection error is small, and enough of the frames are in
// it. A model that fails is an error naming the reason, never a silent success.
#pragma once
#include <string>
#include <vector>

#include "stages/core/classical/options.h"
#include "stages/core/classical/reconstruction.h"

namespace dage {

struct ModelCheck {
  bool ok = true;
  std::string reason;  // one line, when !ok
};

ModelCheck CheckModel(const SfmReconstruction& r, const MapperOptions& opt, const std::vector<std::string>& names);

}  // namespace dage
