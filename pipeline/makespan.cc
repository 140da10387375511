#include "pipeline/makespan.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <queue>
#include <sstream>
#include <thread>

#include "base/error.h"
#include "pipeline/stage_registry.h"
#include "scene/json_utils.h"

namespace dage {
namespace {

struct MeasuredPhase {
  std::string stage, name;
  std::vector<double> units;  // seconds
  std::vector<int> task;      // per unit: the first unit of the task that ran it (itself when alone)
  double first_start = 0;     // wall clock of its first unit's start, and its last unit's end
  double last_end = 0;        // (0: not recorded)
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace

double ListScheduleMakespan(std::vector<double> units, int slots) {
  if (units.empty()) return 0;
  std::sort(units.rbegin(), units.rend());
  std::priority_queue<double, std::vector<double>, std::greater<double>> load;
  for (int i = 0; i < std::max(1, slots); ++i) load.push(0.0);
  double makespan = 0;
  for (double u : units) {
    const double t = load.top() + u;
    load.pop();
    load.push(t);
    makespan = std::max(makespan, t);
  }
  return makespan;
}

std::string ProjectMakespan(const std::string& workspace, const MakespanOptions& opt) {
  if (opt.nodes.empty()) Fail("--nodes", "names no node count", "give e.g. --nodes 1,4,16,64");
  const nlohmann::json m = ReadJsonFile(workspace + "/manifest.json");
  int measured_images = 0;
  try {
    measured_images = int(ReadJsonFile(workspace + "/ingest/frames.json").at("frames").size());
  } catch (const std::exception&) {
    Fail(workspace + "/ingest/frames.json", "is missing or malformed", "project from a workspace whose ingest stage has run");
  }
  std::vector<MeasuredPhase> phases;
  bool any_units = false;
  for (const std::string& stage : StageNames()) {
    if (!m["stages"].contains(stage) || m["stages"][stage].value("status", "") != "done") continue;
    const nlohmann::json& st = m["stages"][stage];
    if (st.contains("units") && st["units"].is_object()) {
      any_units = true;
      std::vector<MeasuredPhase> own;
      for (const auto& [name, list] : st["units"].items()) {
        MeasuredPhase p{stage, name, {}, {}, 1e300, 0};
        for (const auto& r : list) {
          p.units.push_back(r.value("seconds", 0.0));
          p.task.push_back(r.value("task_first", r.value("unit", 0)));
          p.first_start = std::min(p.first_start, r.value("start", 0.0));
          p.last_end = std::max(p.last_end, r.value("end", 0.0));
        }
        own.push_back(p);
      }
      // Phases in the order they ran.
      std::sort(own.begin(), own.end(), [](const MeasuredPhase& a, const MeasuredPhase& b) { return a.first_start < b.first_start; });
      phases.insert(phases.end(), own.begin(), own.end());
    } else {
      phases.push_back({stage, "run", {st.value("seconds", 0.0)}, {0}, 0, 0});
    }
  }
  if (phases.empty()) Fail(workspace + "/manifest.json", "has no finished stage", "project from a finished run");
  // The start latency: each phase's first unit waited for the last of the phase before it
  // (its job's dependency), so the gap is the cluster's time to start a unit.
  std::vector<double> gaps;
  for (size_t i = 1; i < phases.size(); ++i)
    if (phases[i - 1].last_end > 0 && phases[i].last_end > 0 && phases[i].first_start >= phases[i - 1].last_end)
      gaps.push_back(phases[i].first_start - phases[i - 1].last_end);
  const double latency = opt.job_latency >= 0 ? opt.job_latency : Median(gaps);
  double measured_span = 0;
  {
    double first = 1e300, last = 0;
    for (const auto& p : phases)
      if (p.last_end > 0) first = std::min(first, p.first_start), last = std::max(last, p.last_end);
    if (last > 0) measured_span = last - first;
  }
  const int images = opt.images > 0 ? opt.images : measured_images;
  const double ratio = double(images) / std::max(1, measured_images);
  const int cores = opt.cores_per_node > 0 ? opt.cores_per_node : int(std::max(1u, std::thread::hardware_concurrency()));
  // Projected tasks per phase: a many-unit phase has one unit per image (its measured units in
  // turn), opt.units_per_task of them to a task; a one-unit phase scales as
  // ratio^serial_exponent. Every task waits the start latency once.
  struct Projected {
    std::vector<double> tasks;  // seconds
    int units = 0;
    bool serial = false;  // a one-unit phase: it takes a node
  };
  const int per_task = std::max(1, opt.units_per_task);
  std::vector<Projected> projected;
  for (const auto& p : phases) {
    Projected pr;
    if (p.units.size() > 1) {
      pr.units = int(std::lround(p.units.size() * ratio));
      for (int i = 0; i < pr.units; ++i) {
        if (i % per_task == 0) pr.tasks.push_back(latency);
        pr.tasks.back() += p.units[i % p.units.size()];
      }
    } else {
      pr.units = 1;
      pr.serial = true;
      pr.tasks.push_back(p.units[0] * std::pow(ratio, opt.serial_exponent) + latency);
    }
    projected.push_back(pr);
  }
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << "# Makespan projection\n\n";
  s << "Measured: " << workspace << " (" << measured_images << " images); projected to " << images << " images, " << cores
    << " cores per node, one-unit phases scaled by (images ratio)^" << opt.serial_exponent << ".\n\n";
  if (!any_units) s << "This run has no unit records (it ran with --executor local): every stage counts as one unit.\n\n";
  s.precision(2);
  s << "Start latency added to every task: " << latency << " s ("
    << (opt.job_latency >= 0 ? std::string("--job-latency") : "the median of " + std::to_string(gaps.size()) + " gaps between one phase's last unit and the next phase's first")
    << "); " << per_task << " unit(s) of a many-unit phase per task.\n\n";
  s.precision(1);
  s << "| stage | phase | units measured | mean unit s | units projected | tasks projected | core-s projected | longest task s |\n";
  s << "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |\n";
  double critical = 0, serial_total = 0, total_core_s = 0;
  for (size_t i = 0; i < phases.size(); ++i) {
    double sum = 0, longest = 0, measured_sum = 0;
    for (double u : projected[i].tasks) sum += u, longest = std::max(longest, u);
    for (double u : phases[i].units) measured_sum += u;
    critical += longest;
    total_core_s += sum;
    if (projected[i].serial) serial_total += sum;
    s << "| " << phases[i].stage << " | " << phases[i].name << " | " << phases[i].units.size() << " | " << measured_sum / phases[i].units.size() << " | "
      << projected[i].units << " | " << projected[i].tasks.size() << " | " << sum << " | " << longest << " |\n";
  }
  s << "\nCritical path (every task of a phase at once, phases one after another): " << critical << " s; of it one-unit phases: " << serial_total
    << " s.\n\n";
  s << "| nodes | makespan s | makespan h | speed-up over " << opt.nodes.front() << " node(s) | efficiency |\n| ---: | ---: | ---: | ---: | ---: |\n";
  double first = 0;
  for (int n : opt.nodes) {
    double t = 0;
    for (const auto& p : projected) t += p.serial ? p.tasks[0] : ListScheduleMakespan(p.tasks, n * cores);
    if (first == 0) first = t;
    const double speedup = first / t, nodes_ratio = double(n) / opt.nodes.front();
    s << "| " << n << " | " << t << " | ";
    s.precision(2);
    s << t / 3600 << " | " << speedup << " | " << speedup / nodes_ratio << " |\n";
    s.precision(1);
  }
  s << "\nTotal work: " << total_core_s << " core-s.\n";
  if (measured_span > 0) {
    // The model against the run it was measured on: its tasks on one node of its cores.
    double t = 0;
    for (const auto& p : phases) {
      std::map<int, double> tasks;
      for (size_t i = 0; i < p.units.size(); ++i) tasks[p.task[i]] += p.units[i];
      std::vector<double> u;
      for (const auto& [first, sec] : tasks) u.push_back(sec + latency);
      t += p.units.size() == 1 ? u[0] : ListScheduleMakespan(u, cores);
    }
    s << "\nCheck against the measured run: its units took " << measured_span << " s from the first start to the last end; the model gives " << t
      << " s for it on one node of " << cores << " cores.\n";
  }
  return s.str();
}

}  // namespace dage
