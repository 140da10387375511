// A pipeline stage as an object: its name, the option sections it owns, an algorithm version,
// and a Run that reads earlier stages' outputs from the workspace and writes its own into a
// fresh folder. pipeline/ runs the stages in order; a stage never includes pipeline/.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "base/options_model.h"

namespace dage {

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
};

using StageList = std::vector<std::unique_ptr<Stage>>;

}  // namespace dage
