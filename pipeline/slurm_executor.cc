#include "pipeline/slurm_executor.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include "base/atomic_file.h"
#include "base/error.h"
#include "base/progress.h"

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

struct PhaseJobs {
  std::string name;  // "finish": the stage's Run
  int units = 1;
  long job = 0;                // the job (array) now submitted for the missing units
  std::vector<int> failures;   // per unit: tasks that ended without its record
};

class SlurmStageRun {
 public:
  SlurmStageRun(Stage& stage, const UnitPlan& plan, const SlurmOptions& opt) : stage_(stage), plan_(plan), opt_(opt) {}

  void Run() {
    const StageContext ctx{plan_.workspace, plan_.out_dir, plan_.prediction_dir, plan_.work_dir};
    for (const auto& p : stage_.Phases(ctx)) phases_.push_back({p.name, p.units, 0, std::vector<int>(p.units, 0)});
    phases_.push_back({"finish", 1, 0, {0}});
    fs::create_directories(plan_.work_dir + "/logs");
    SubmitFrom(0);
    std::string last_status;
    // The first phase with units not done. Records are never removed while the stage runs, so it
    // only moves forward: the phases before it are not checked again on every poll.
    int k = 0;
    while (true) {
      if (Progress::InterruptRequested()) {
        CancelFrom(0);
        Fail(plan_.workspace, "interrupted; the stage's Slurm jobs are cancelled", "re-run the same command to resume (finished units are kept)");
      }
      while (k < int(phases_.size()) && Missing(k).empty()) ++k;
      if (k == int(phases_.size())) return;
      PhaseJobs& ph = phases_[k];
      if (ph.job != 0 && InQueue(ph.job)) {
        const std::string status = Status(k);
        // Progress on a terminal or with -v, one line per change (units done, running).
        if (status != last_status && Progress::Enabled()) std::fprintf(stderr, "%s\n", status.c_str());
        last_status = status;
        std::this_thread::sleep_for(std::chrono::duration<double>(opt_.poll_seconds));
        continue;
      }
      // The phase's job has left the queue with units not done: failed, cancelled or pre-empted.
      const std::vector<int> missing = Missing(k);
      for (int i : missing) {
        const UnitId u{ph.name, i};
        if (++ph.failures[i] >= opt_.max_attempts) {
          CancelFrom(k + 1);
          Fail(stage_.Name() + " unit " + u.Name(), "failed " + std::to_string(ph.failures[i]) + " times on Slurm; its log: " + UnitLogPath(plan_.work_dir, u),
               "read the log, fix the cause and re-run the same command (finished units are kept)");
        }
        spdlog::warn("slurm: {} unit {} did not finish (attempt {} of {}); resubmitting", stage_.Name(), u.Name(), ph.failures[i], opt_.max_attempts);
      }
      CancelFrom(k + 1);
      SubmitFrom(k);
    }
  }

 private:
  std::vector<int> Missing(int k) const {
    std::vector<int> m;
    for (int i = 0; i < phases_[k].units; ++i)
      if (!UnitDone(plan_.work_dir, {phases_[k].name, i})) m.push_back(i);
    return m;
  }

  // Submits the missing units of phase k and every later phase, each after the one before.
  void SubmitFrom(int k) {
    long dependency = 0;
    for (int j = k; j < int(phases_.size()); ++j) {
      const std::vector<int> m = Missing(j);
      phases_[j].job = 0;
      if (m.empty()) continue;
      phases_[j].job = Submit(phases_[j], m, dependency);
      dependency = phases_[j].job;
    }
  }

  long Submit(const PhaseJobs& ph, const std::vector<int>& units, long dependency) {
    const std::string self = SelfExecutable();
    std::string cmd = "sbatch --parsable --job-name=" + Quote("dage-" + stage_.Name() + "-" + ph.name) + CommonArgs(opt_);
    const std::string logs = plan_.work_dir + "/logs/";
    std::string run = "exec " + Quote(self) + " -v run-unit " + Quote(plan_.workspace) + " " + Quote(stage_.Name()) + " ";
    if (ph.name == "finish") {
      // The stage's Run on a whole node, with all its cores, as a local run has them.
      cmd += " --exclusive --output=" + Quote(logs + "finish.log");
      run += "finish";
    } else {
      std::string array = ArraySpec(units);
      if (opt_.max_parallel > 0) array += "%" + std::to_string(opt_.max_parallel);
      cmd += " --array=" + array + " --cpus-per-task=1 --output=" + Quote(logs + ph.name + "-%a.log");
      run += Quote(ph.name) + ":\"$SLURM_ARRAY_TASK_ID\"";
    }
    if (dependency) cmd += " --dependency=afterok:" + std::to_string(dependency) + " --kill-on-invalid-dep=yes";
    cmd += " --wrap " + Quote(run);
    std::string out;
    const int rc = Shell(cmd, &out);
    long id = 0;
    if (rc == 0) id = std::atol(out.c_str());
    if (rc != 0 || id <= 0) {
      CancelFrom(0);
      Fail("sbatch", "refused the " + stage_.Name() + " " + ph.name + " jobs: " + out.substr(0, out.find('\n')), "check --partition and --slurm-args");
    }
    spdlog::info("slurm: {} {}: job {} ({} units)", stage_.Name(), ph.name, id, units.size());
    return id;
  }

  bool InQueue(long job) const {
    std::string out;
    if (Shell("squeue -h -j " + std::to_string(job) + " -o %i", &out) != 0) return false;
    return out.find_first_not_of(" \n") != std::string::npos;
  }

  void CancelFrom(int k) {
    for (int j = k; j < int(phases_.size()); ++j)
      if (phases_[j].job) {
        Shell("scancel " + std::to_string(phases_[j].job));
        phases_[j].job = 0;
      }
  }

  // "core photometric: 5 of 12 done, 2 running, 1 resubmitted, ETA 40 s"
  std::string Status(int k) const {
    const PhaseJobs& ph = phases_[k];
    int done = 0, resubmitted = 0;
    double seconds = 0;
    for (int i = 0; i < ph.units; ++i) {
      resubmitted += ph.failures[i] > 0;
      const std::string rec = UnitRecordPath(plan_.work_dir, {ph.name, i});
      if (!fs::exists(rec)) continue;
      ++done;
      try {
        seconds += nlohmann::json::parse(ReadFile(rec)).value("seconds", 0.0);
      } catch (const std::exception&) {
      }
    }
    std::string out;
    Shell("squeue -h -r -t RUNNING -j " + std::to_string(ph.job) + " -o %i", &out);
    const int running = int(std::count(out.begin(), out.end(), '\n'));
    std::ostringstream s;
    s << "slurm: " << stage_.Name() << " " << ph.name << ": " << done << " of " << ph.units << " done, " << running << " running";
    if (resubmitted) s << ", " << resubmitted << " resubmitted";
    if (done > 0 && running > 0) s << ", ETA " << int(seconds / done * (ph.units - done) / running + 0.5) << " s";
    return s.str();
  }

  Stage& stage_;
  const UnitPlan& plan_;
  const SlurmOptions& opt_;
  std::vector<PhaseJobs> phases_;
};

}  // namespace

void ProbeSlurmWorkspace(const std::string& workspace, const SlurmOptions& opt) {
  RequireSlurm();
  const std::string marker = fs::absolute(workspace).string() + "/.slurm-probe";
  std::random_device rd;
  const std::string token = std::to_string(rd()) + std::to_string(rd());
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

void RunStageOnSlurm(Stage& stage, const UnitPlan& plan, const SlurmOptions& opt) {
  WriteUnitPlan(plan);
  SlurmStageRun(stage, plan, opt).Run();
}

}  // namespace dage
