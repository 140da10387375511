#include "pipeline/slurm_executor.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include "base/atomic_file.h"
#include "base/json_file.h"
#include "base/error.h"
#include "base/progress.h"
#include "pipeline/pipeline.h"
#include "pipeline/stage_plan.h"
#include "pipeline/workspace.h"
#include "scene/json_utils.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs a shell command; returns its exit status, stdout and stderr into *out.
int Shell(const std::string& cmd, std::string* out = nullptr) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::string text;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) text.append(buf, n);
  const int status = pclose(p);
  if (out) *out = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

std::string SelfExecutable() {
  std::error_code ec;
  std::string p = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec) return "dage";
  // The binary was replaced on disk since this process started (rebuilt, upgraded): the tasks
  // run the one now at that path.
  const std::string deleted = " (deleted)";
  if (p.size() > deleted.size() && p.compare(p.size() - deleted.size(), deleted.size(), deleted) == 0) p.resize(p.size() - deleted.size());
  return p;
}

// The sbatch arguments every job gets: partition and the user's own.
std::string CommonArgs(const SlurmOptions& opt) {
  std::string a = " --chdir=" + Quote(fs::current_path().string());
  if (!opt.partition.empty()) a += " --partition=" + Quote(opt.partition);
  if (!opt.extra_args.empty()) a += " " + opt.extra_args;
  return a;
}

void RequireSlurm() {
  if (Shell("command -v sbatch && command -v squeue && command -v scancel") != 0)
    Fail("--executor slurm", "needs sbatch, squeue and scancel on the PATH", "install the Slurm client (slurm-client) or use --executor local");
}

// "0-11" for a run of indices, else "3,7,9".
std::string ArraySpec(const std::vector<int>& idx) {
  bool contiguous = true;
  for (size_t i = 1; i < idx.size(); ++i) contiguous &= idx[i] == idx[i - 1] + 1;
  if (contiguous && idx.size() > 1) return std::to_string(idx.front()) + "-" + std::to_string(idx.back());
  std::string s;
  for (int i : idx) s += (s.empty() ? "" : ",") + std::to_string(i);
  return s;
}

bool InQueue(const std::string& job) {
  std::string out;
  if (Shell("squeue -h -j " + job + " -o %i", &out) != 0) return false;
  return out.find_first_not_of(" \n") != std::string::npos;
}
bool InQueue(long job) { return InQueue(std::to_string(job)); }

// Waits (a minute at most) until the cancelled jobs have left the queue, so that none of their
// units writes into the workspace afterwards.
void WaitUntilGone(std::vector<std::string> jobs) {
  for (int tries = 0; tries < 60 && !jobs.empty(); ++tries) {
    jobs.erase(std::remove_if(jobs.begin(), jobs.end(), [](const std::string& j) { return !InQueue(j); }), jobs.end());
    if (!jobs.empty()) std::this_thread::sleep_for(std::chrono::seconds(1));
  }
}

// One job (array) of the chain: a stage's planning, one of its phases, or its finish.
struct ChainJob {
  int stage = 0;      // index into the chain
  std::string phase;  // "plan", a phase of Stage::Phases, "finish"
  int units = 1;
  long job = 0;               // the job (array) now submitted for the missing units
  std::vector<int> failures;  // per unit: tasks that ended without its result
};

// "<ws>/.slurm-jobs.json": the jobs a driver submitted for the workspace, {"<id>": "<name>"}.
// A driver that was killed leaves them queued or running; the next run cancels them before it
// submits its own, so no two runs' units write the same files.
std::string JobsRecordPath(const std::string& workspace) { return workspace + "/" + kSlurmJobsRecord; }

}  // namespace

std::string NewRunToken() {
  std::random_device rd;
  return std::to_string(rd()) + std::to_string(rd());
}

void CancelSlurmJobsOfAnEarlierRun(const std::string& workspace) {
  const std::string path = JobsRecordPath(workspace);
  if (!fs::exists(path)) return;
  nlohmann::json jobs;
  try {
    jobs = ReadJsonFile(path);
  } catch (const std::exception&) {
    jobs = nlohmann::json::object();
  }
  std::vector<std::string> cancelled;
  for (const auto& [id, name] : jobs.items()) {
    if (!name.is_string()) continue;
    // Only a job that still has the recorded name: job ids start again on a cluster whose
    // state was reset, and another user's job of that id is not ours to cancel.
    std::string out;
    if (Shell("squeue -h -j " + id + " -o %j", &out) != 0) continue;
    out.erase(std::remove(out.begin(), out.end(), '\n'), out.end());
    if (out != name.get<std::string>()) continue;
    Shell("scancel " + id);
    cancelled.push_back(id);
  }
  WaitUntilGone(cancelled);
  if (!cancelled.empty()) spdlog::warn("slurm: cancelled {} job(s) that an earlier run of {} left in the queue (its finished units are kept)", cancelled.size(), workspace);
  std::error_code ec;
  fs::remove(path, ec);
}

namespace {

class SlurmChainRun {
 public:
  SlurmChainRun(const std::vector<ChainStage>& chain, const std::string& workspace, const std::string& token, const SlurmOptions& opt)
      : chain_(chain), workspace_(workspace), token_(token), opt_(opt), plans_(chain.size()) {
    for (int c = 0; c < int(chain_.size()); ++c) {
      fs::create_directories(StageWorkRoot(workspace_, chain_[c].stage) + "/logs");
      jobs_.push_back({c, "plan", 1, 0, {0}});
      for (const auto& p : chain_[c].phases) jobs_.push_back({c, p.name, p.units, 0, std::vector<int>(p.units, 0)});
      jobs_.push_back({c, "finish", 1, 0, {0}});
    }
  }

  // The stage of the first job not done: the one a failure is recorded against.
  const std::string& CurrentStage() const { return chain_[jobs_[std::min(current_, int(jobs_.size()) - 1)].stage].stage; }

  void Run() {
    SubmitFrom(0);
    std::string last_status;
    // The first job with units not done. What is done stays done while the chain runs (a
    // committed stage's scratch goes, but then the manifest says so), so it only moves forward:
    // the jobs before it are not checked again on every poll.
    while (true) {
      if (Progress::InterruptRequested())
        Fail(workspace_, "interrupted; the run's Slurm jobs are cancelled", "re-run the same command to resume (finished units are kept)");
      while (current_ < int(jobs_.size()) && Missing(current_).empty()) ++current_;
      if (current_ == int(jobs_.size())) return;
      ChainJob& cj = jobs_[current_];
      if (cj.job != 0 && InQueue(cj.job)) {
        const std::string status = Status(current_);
        // Progress on a terminal or with -v, one line per change (units done, running).
        if (status != last_status && Progress::Enabled()) std::fprintf(stderr, "%s\n", status.c_str());
        last_status = status;
        std::this_thread::sleep_for(std::chrono::duration<double>(opt_.poll_seconds));
        continue;
      }
      // The job has left the queue with units not done: failed, cancelled or pre-empted (and
      // every job after it, which waited for it, was killed by Slurm or is cancelled here).
      const std::vector<int> missing = Missing(current_);
      const std::string& stage = chain_[cj.stage].stage;
      for (int i : missing) {
        const UnitId u{cj.phase, i};
        if (++cj.failures[i] >= opt_.max_attempts)
          Fail(stage + " unit " + u.Name(), "failed " + std::to_string(cj.failures[i]) + " times on Slurm; its log: " + LogOf(stage, u),
               "read the log, fix the cause and re-run the same command (finished units are kept)");
        spdlog::warn("slurm: {} unit {} did not finish (attempt {} of {}); resubmitting", stage, u.Name(), cj.failures[i], opt_.max_attempts);
      }
      CancelFrom(current_ + 1);
      SubmitFrom(current_);
    }
  }

  std::vector<StageOutcome> Outcomes() {
    std::vector<StageOutcome> out;
    const nlohmann::json manifest = ReadJsonFile(workspace_ + "/manifest.json");
    for (int c = 0; c < int(chain_.size()); ++c) {
      const UnitPlan* p = Plan(c);
      const std::string& name = chain_[c].stage;
      if (p && p->up_to_date) out.push_back({name, "up-to-date", 0});
      else out.push_back({name, "ran", manifest["stages"][name].value("seconds", 0.0)});
    }
    return out;
  }

  // Cancels every job of the chain and waits until they have left the queue, so that no unit
  // writes into the workspace after the driver gives up.
  void CancelAll() {
    std::vector<std::string> ids;
    for (const auto& cj : jobs_)
      if (cj.job) ids.push_back(std::to_string(cj.job));
    CancelFrom(0);
    WaitUntilGone(ids);
  }

 private:
  // The stage's plan once its planning unit has written it for this run; nullptr before.
  const UnitPlan* Plan(int c) {
    if (plans_[c]) return &*plans_[c];
    if (!fs::exists(UnitPlanPath(workspace_, chain_[c].stage))) return nullptr;
    try {
      UnitPlan p = ReadUnitPlan(workspace_, chain_[c].stage);
      if (!p.planned || p.token != token_) return nullptr;
      plans_[c] = p;
    } catch (const Error&) {
      return nullptr;
    }
    return &*plans_[c];
  }

  int PerTask() const { return std::max(1, opt_.units_per_task); }

  // The log of the task that ran unit u.
  std::string LogOf(const std::string& stage, const UnitId& u) const {
    if (u.Single() || PerTask() == 1) return UnitLogPath(workspace_, stage, u);
    return StageWorkRoot(workspace_, stage) + "/logs/" + u.phase + "-task" + std::to_string(u.index / PerTask()) + ".log";
  }

  std::vector<int> Missing(int k) {
    const ChainJob& cj = jobs_[k];
    std::vector<int> all(cj.units);
    for (int i = 0; i < cj.units; ++i) all[i] = i;
    const UnitPlan* p = Plan(cj.stage);
    if (cj.phase == "plan") return p ? std::vector<int>{} : all;
    if (!p) return all;
    if (p->up_to_date) return {};
    if (cj.phase == "finish") return PlannedStageCommitted(*p) ? std::vector<int>{} : all;
    std::vector<int> m;
    for (int i : all)
      if (!UnitDone(p->work_dir, {cj.phase, i})) m.push_back(i);
    // The stage's finish may have run and committed it (removing its scratch, records included)
    // between two polls: then every unit of it is done. Planning creates the scratch, so while
    // it exists the manifest need not be read on every poll.
    if (!m.empty() && !fs::exists(p->work_dir) && PlannedStageCommitted(*p)) return {};
    return m;
  }

  // Submits the missing units of job k and of every later job, each after the one before.
  void SubmitFrom(int k) {
    long dependency = 0;
    for (int j = k; j < int(jobs_.size()); ++j) {
      const std::vector<int> m = Missing(j);
      jobs_[j].job = 0;
      if (m.empty()) continue;
      jobs_[j].job = Submit(jobs_[j], m, dependency);
      dependency = jobs_[j].job;
    }
  }

  long Submit(const ChainJob& cj, const std::vector<int>& units, long dependency) {
    const std::string& stage = chain_[cj.stage].stage;
    const std::string self = SelfExecutable(), name = "dage-" + stage + "-" + cj.phase;
    std::string cmd = "sbatch --parsable --job-name=" + Quote(name) + CommonArgs(opt_);
    const std::string logs = StageWorkRoot(workspace_, stage) + "/logs/";
    std::string run = "exec " + Quote(self) + " -v run-unit " + Quote(workspace_) + " " + Quote(stage) + " ";
    if (cj.phase == "finish") {
      // The stage's Run on a whole node, with all its cores, as a local run has them.
      cmd += " --exclusive --output=" + Quote(logs + "finish.log");
      run += "finish";
    } else if (cj.phase == "plan") {
      cmd += " --cpus-per-task=1 --output=" + Quote(logs + "plan.log");
      run += "plan";
    } else {
      // Task g runs units g*K .. g*K+K-1 (run-unit skips those done and stops at the last); with
      // K = 1 the task is the unit.
      std::vector<int> tasks;
      for (int u : units)
        if (tasks.empty() || tasks.back() != u / PerTask()) tasks.push_back(u / PerTask());
      std::string array = ArraySpec(tasks);
      if (opt_.max_parallel > 0) array += "%" + std::to_string(opt_.max_parallel);
      cmd += " --array=" + array + " --cpus-per-task=1";
      if (PerTask() == 1) {
        cmd += " --output=" + Quote(logs + cj.phase + "-%a.log");
        run += Quote(cj.phase) + ":\"$SLURM_ARRAY_TASK_ID\"";
      } else {
        const std::string k = std::to_string(PerTask());
        cmd += " --output=" + Quote(logs + cj.phase + "-task%a.log");
        run += Quote(cj.phase) + ":\"$((SLURM_ARRAY_TASK_ID*" + k + "))-$((SLURM_ARRAY_TASK_ID*" + k + "+" + k + "-1))\"";
      }
    }
    if (dependency) cmd += " --dependency=afterok:" + std::to_string(dependency) + " --kill-on-invalid-dep=yes";
    cmd += " --wrap " + Quote(run);
    std::string out;
    const int rc = Shell(cmd, &out);
    long id = 0;
    if (rc == 0) id = std::atol(out.c_str());
    if (rc != 0 || id <= 0)
      Fail("sbatch", "refused the " + stage + " " + cj.phase + " jobs: " + out.substr(0, out.find('\n')), "check --partition and --slurm-args");
    submitted_[std::to_string(id)] = name;
    WriteJsonFile(JobsRecordPath(workspace_), submitted_);
    if (dependency) spdlog::info("slurm: {} {}: job {} ({} units), after job {}", stage, cj.phase, id, units.size(), dependency);
    else spdlog::info("slurm: {} {}: job {} ({} units)", stage, cj.phase, id, units.size());
    return id;
  }

  void CancelFrom(int k) {
    for (int j = k; j < int(jobs_.size()); ++j)
      if (jobs_[j].job) {
        Shell("scancel " + std::to_string(jobs_[j].job));
        jobs_[j].job = 0;
      }
  }

  // "slurm: core photometric: 5 of 12 done, 2 running, 1 resubmitted, ETA 40 s"
  std::string Status(int k) {
    const ChainJob& cj = jobs_[k];
    const UnitPlan* p = Plan(cj.stage);
    int done = 0, resubmitted = 0;
    double seconds = 0;
    for (int i = 0; i < cj.units; ++i) {
      resubmitted += cj.failures[i] > 0;
      if (!p || cj.phase == "plan" || cj.phase == "finish") continue;
      const std::string rec = UnitRecordPath(p->work_dir, {cj.phase, i});
      if (!fs::exists(rec)) continue;
      ++done;
      try {
        seconds += nlohmann::json::parse(ReadFile(rec)).value("seconds", 0.0);
      } catch (const std::exception&) {
      }
    }
    std::string out;
    Shell("squeue -h -r -t RUNNING -j " + std::to_string(cj.job) + " -o %i", &out);
    const int running = int(std::count(out.begin(), out.end(), '\n'));
    std::ostringstream s;
    s << "slurm: " << chain_[cj.stage].stage << " " << cj.phase << ": " << done << " of " << cj.units << " done, " << running << " running";
    if (resubmitted) s << ", " << resubmitted << " resubmitted";
    if (done > 0 && running > 0) s << ", ETA " << int(seconds / done * (cj.units - done) / running + 0.5) << " s";
    return s.str();
  }

  const std::vector<ChainStage>& chain_;
  const std::string workspace_, token_;
  const SlurmOptions& opt_;
  std::vector<std::optional<UnitPlan>> plans_;
  std::vector<ChainJob> jobs_;
  int current_ = 0;
  nlohmann::json submitted_ = nlohmann::json::object();  // every job of this run, JobsRecordPath
};

}  // namespace

void ProbeSlurmWorkspace(const std::string& workspace, const SlurmOptions& opt) {
  RequireSlurm();
  const std::string marker = fs::absolute(workspace).string() + "/.slurm-probe";
  const std::string token = NewRunToken();
  WriteFileAtomically(marker, token + "\n");
  std::string out;
  const int rc = Shell("sbatch --wait --parsable --job-name=dage-probe --output=/dev/null" + CommonArgs(opt) + " --wrap " +
                           Quote("grep -qx " + token + " " + Quote(marker)),
                       &out);
  std::error_code ec;
  fs::remove(marker, ec);
  if (rc != 0)
    Fail(workspace, "is not visible from the Slurm compute nodes (a probe job could not read " + marker + "; sbatch: " + out.substr(0, out.find('\n')) + ")",
         "put the workspace on a file system every node mounts (NFS, Lustre, BeeGFS) under the same path");
  spdlog::info("slurm: the compute nodes see {}", workspace);
}

std::vector<StageOutcome> RunChainOnSlurm(const std::vector<ChainStage>& chain, const std::string& workspace, const std::string& token,
                                          const SlurmOptions& opt) {
  RequireSlurm();
  SlurmChainRun run(chain, workspace, token, opt);
  std::error_code ec;
  try {
    run.Run();
  } catch (const Error& e) {
    run.CancelAll();
    fs::remove(JobsRecordPath(workspace), ec);
    Workspace(workspace).MarkFailed(run.CurrentStage(), e.what());
    throw;
  }
  fs::remove(JobsRecordPath(workspace), ec);
  std::vector<StageOutcome> out = run.Outcomes();
  // Done: the plans and logs go; after a failure they stay for the next run and the reader.
  for (const auto& c : chain) fs::remove_all(StageWorkRoot(workspace, c.stage), ec);
  return out;
}

}  // namespace dage
