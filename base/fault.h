// Fault injection for the kill/resume tests: DAGE_FAULT="STAGE:POINT[=N]" makes the process kill
// itself with SIGKILL when STAGE reaches POINT: "start" (the stage folder exists, nothing
// written), "frame=N" (the N-th unit of a progress loop finished), "LABEL=N" (the N-th unit of
// the progress loop of that label finished, e.g. "core:mvs=5"), "end" (all outputs written,
// not yet swapped into place). Unset, every check is one branch on a cached flag.
#pragma once
#include <string>

namespace dage {

// The stage whose points are checked (set by the runner before each stage).
void SetFaultStage(const std::string& stage);
// Kills the process when DAGE_FAULT names the current stage and this point (and count).
void FaultPoint(const std::string& point, int count = -1);

}  // namespace dage
