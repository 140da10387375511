// A pipeline stage as an object: its name, the option sections it owns, an algorithm version,
// and a Run that reads earlier stages' outputs from the workspace and writes its own into a
// fresh folder. pipeline/ runs the stages in order; a stage never includes pipeline/.
#pragma once
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "base/options_model.h"

namespace dage {

// A stage may write this file into its folder for how the run went (seconds per part, units
// reused): it is not an output, so it has no checksum in the manifest and does not enter later
// stages' keys; two runs that compute the same outputs differ only in it.
inline constexpr const char* kStageTimingFile = "timing.json";

struct StageContext {
  std::string workspace;       // the workspace root
  std::string out_dir;         // this stage writes here only (swapped into place when Run returns)
  std::string prediction_dir;  // folder of the latest prediction.json of an earlier stage ("" if none)
  // Scratch space for resumable sub-units of this stage ("<workspace>/<stage>.work/<key>"): it
  // survives a failed or killed Run with the same key and is removed once the stage is done.
  std::string work_dir;
  // Folder of an earlier, finished stage ("<workspace>/<stage>").
  std::string StageDir(const std::string& stage) const { return workspace + "/" + stage; }
};

// A step of a stage's work made of units that are independent of each other, given the earlier
// stages and the earlier phases of the same stage (PatchMatch: every frame's photometric map,
// then every frame's geometric map). A unit writes only its own files under the stage's
// work_dir, atomically, so it can run in another process or on another machine that sees the
// workspace, and be re-run after a kill.
struct WorkPhase {
  std::string name;
  int units = 0;
};

class Stage {
 public:
  virtual ~Stage() = default;
  virtual std::string Name() const = 0;
  // Bumped whenever the stage computes something different from the same inputs and options,
  // so results of an older algorithm are never taken as current.
  virtual int AlgorithmVersion() const = 0;
  // The option sections this stage owns; all of them enter its key. Fields with the unit
  // "path" also enter it by the contents of what they name.
  virtual std::vector<OptionSection> Options() = 0;
  // False: the stage is recorded as skipped (for example refine without --refine).
  virtual bool Enabled() const { return true; }
  // Checks option values that the types alone do not (throws dage::Error naming the option).
  virtual void Check() const {}
  // Does the work; writes report.json and, for a stage that changes poses, prediction.json.
  virtual void Run(const StageContext& ctx) = 0;
  // The phases that may run as separate units before Run, which then finds their results in
  // ctx.work_dir instead of computing them (empty: the stage is one unit, Run). Read after the
  // earlier stages are done; the count may depend on their outputs (frames ingested).
  virtual std::vector<WorkPhase> Phases(const StageContext& /*ctx*/) { return {}; }
  // True when later stages' Phases() count this stage's outputs (ingest: the frames), so a
  // cluster run can submit the units of the stages after it only once it is done.
  virtual bool ShapesLaterUnits() const { return false; }
  // Computes unit `unit` (0-based) of phase `phase` of Phases() into ctx.work_dir.
  virtual void RunUnit(const StageContext& ctx, const std::string& phase, int unit) {
    (void)ctx, (void)unit;
    throw std::logic_error("stage " + Name() + " has no phase " + phase);
  }
};

using StageList = std::vector<std::unique_ptr<Stage>>;

}  // namespace dage
