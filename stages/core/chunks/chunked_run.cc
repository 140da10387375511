#include "stages/core/chunks/chunked_run.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>

#include "base/error.h"
#include "base/job_pool.h"
#include "base/json_file.h"
#include "base/progress.h"
#include "export/frames_io.h"
#include "export/npy_io.h"
#include "export/prediction_io.h"
#include "scene/json_utils.h"
#include "stages/core/chunks/chunk_alignment.h"
#include "stages/core/chunks/chunk_plan.h"
#include "stages/core/chunks/loop_closure.h"
#include "stages/core/chunks/pose_graph.h"

namespace dage {
namespace fs = std::filesystem;
namespace {

std::string Stem(const char* prefix, int a, int b = -1) {
  char buf[64];
  if (b < 0) std::snprintf(buf, sizeof buf, "%s_%05d", prefix, a);
  else std::snprintf(buf, sizeof buf, "%s_%05d_%05d", prefix, a, b);
  return buf;
}

std::string ChunkDir(const ChunkedRunSetup& setup, int c) { return setup.work_dir + "/" + Stem("chunk", c); }

std::vector<std::string> ReadLines(const std::string& path) {
  std::vector<std::string> out;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// The core could not solve a unit (its error message in what()).
struct UnitUnsolved : Error {
  using Error::Error;
};

// What solving one sub-workspace gave: computed now or found finished (reused).
struct UnitResult {
  double seconds = 0;
  bool reused = false;
  nlohmann::json report = nlohmann::json::object();
};

// Where a sub-workspace for frames idx stands. prediction.json is written last, so its presence
// (with the same frame list) marks a finished unit; a unit the core could not solve says so in
// failed.txt, and a resumed run does not try again.
enum class UnitState { kTodo, kSolved, kUnsolved };
UnitState StateOf(const std::string& dir, const std::vector<std::string>& names) {
  if (ReadLines(dir + "/frames.txt") != names) return UnitState::kTodo;
  if (fs::exists(dir + "/failed.txt")) return UnitState::kUnsolved;
  if (fs::exists(dir + "/prediction.json")) return UnitState::kSolved;
  return UnitState::kTodo;
}

std::vector<std::string> NamesOf(const std::vector<Frame>& frames, const std::vector<int>& idx) {
  std::vector<std::string> out;
  for (int i : idx) out.push_back(frames[i].name);
  return out;
}

// One sub-workspace: the core's prediction for frames idx, computed once and left on disk (read
// it with ReadPrediction).
UnitResult EnsureUnit(const std::string& dir, const std::vector<Frame>& all, const std::vector<int>& idx, ChunkUnitKind kind, const ChunkSolver& solve) {
  const std::vector<std::string> names = NamesOf(all, idx);
  UnitResult out;
  const UnitState state = StateOf(dir, names);
  if (state == UnitState::kUnsolved) throw UnitUnsolved(ReadFile(dir + "/failed.txt"));
  if (state == UnitState::kSolved) {
    out.reused = true;
    if (fs::exists(dir + "/report.json")) out.report = ReadJsonFile(dir + "/report.json");
    out.seconds = out.report.value("seconds_unit", 0.0);
    return out;
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  {
    std::string text;
    for (const auto& n : names) text += n + "\n";
    WriteFileAtomically(dir + "/frames.txt", text);
  }
  std::vector<Frame> sub;
  for (int i : idx) {
    Frame f = all[i];
    if (f.image.empty()) f.image = LoadFrameImage(f);
    sub.push_back(std::move(f));
  }
  const auto t0 = std::chrono::steady_clock::now();
  nlohmann::json rep = nlohmann::json::object();
  Prediction p;
  try {
    p = solve(sub, idx, kind, &rep);
  } catch (const Error& e) {
    // An interrupt is not the unit's failure; anything else the core refused is.
    if (Progress::InterruptRequested()) throw;
    WriteFileAtomically(dir + "/failed.txt", e.what());
    throw UnitUnsolved(e.what());
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (p.frames.size() != idx.size()) Fail(dir, "the core returned " + std::to_string(p.frames.size()) + " frames for " + std::to_string(idx.size()), "report this as a bug");
  rep["seconds_unit"] = out.seconds;
  WriteJsonFile(dir + "/report.json", rep);
  WritePrediction(dir, p);
  out.report = rep;
  return out;
}

std::vector<int> Range(int b, int e) {
  std::vector<int> v;
  for (int i = b; i < e; ++i) v.push_back(i);
  return v;
}

nlohmann::json FitJson(const ChunkFit& f) {
  return {{"method", f.method}, {"frames", f.frames}, {"pairs", f.pairs}, {"median_residual_rel", f.RelativeResidual()},
          {"inlier_share", f.inlier_share}, {"scale", f.b_to_a.s}, {"ok", f.ok}};
}

// The chunk holding frame i farthest from its edges.
int ChunkOf(const std::vector<ChunkRange>& chunks, int i) {
  int best = -1, margin = -1;
  for (int c = 0; c < int(chunks.size()); ++c)
    if (i >= chunks[c].begin && i < chunks[c].end) {
      const int m = std::min(i - chunks[c].begin, chunks[c].end - 1 - i);
      if (m > margin) margin = m, best = c;
    }
  return best;
}

// Chunk predictions read back from their sub-workspaces, a few at a time.
class ChunkCache {
 public:
  explicit ChunkCache(std::string work) : work_(std::move(work)) {}
  const Prediction& Get(int c) {
    for (auto& [k, p] : held_)
      if (k == c) return *p;
    if (held_.size() >= 3) held_.erase(held_.begin());
    held_.emplace_back(c, std::make_unique<Prediction>(ReadPrediction(work_ + "/" + Stem("chunk", c))));
    return *held_.back().second;
  }

 private:
  std::string work_;
  std::vector<std::pair<int, std::unique_ptr<Prediction>>> held_;
};

}  // namespace

ChunkLayout ResolveChunkLayout(const ChunkOptions& o, int n) {
  ChunkLayout l;
  l.size = o.size > 0 ? o.size : n;
  l.overlap = o.overlap >= 0 ? o.overlap : std::max(1, l.size / 2);
  l.loop_min_gap = o.loop_min_gap >= 0 ? o.loop_min_gap : l.size;
  l.loop_nms = o.loop_nms >= 0 ? o.loop_nms : std::max(1, l.size / 4);
  return l;
}

namespace {
std::vector<ChunkRange> ChunksFor(const ChunkOptions& opt, int n) {
  const ChunkLayout lay = ResolveChunkLayout(opt, n);
  return PlanChunks(n, lay.size, lay.overlap);
}
}  // namespace

int ChunkCount(const ChunkOptions& opt, int n) { return int(ChunksFor(opt, n).size()); }

void SolveChunk(const std::vector<Frame>& frames, const ChunkOptions& opt, const ChunkSolver& solve, const ChunkedRunSetup& setup, int c) {
  const std::vector<ChunkRange> chunks = ChunksFor(opt, int(frames.size()));
  if (c < 0 || c >= int(chunks.size())) Fail("chunk unit " + std::to_string(c), "is not in the plan of " + std::to_string(chunks.size()) + " chunks", "re-plan the stage");
  fs::create_directories(setup.work_dir);
  try {
    EnsureUnit(ChunkDir(setup, c), frames, Range(chunks[c].begin, chunks[c].end), ChunkUnitKind::kChunk, solve);
  } catch (const UnitUnsolved&) {
    // failed.txt holds the core's answer; the stitching unit reports it as a one-pass run would.
  }
}

nlohmann::json RunChunked(const std::vector<Frame>& frames, const ChunkOptions& opt, const ChunkSolver& solve, const ChunkedRunSetup& setup) {
  const int n = int(frames.size());
  const ChunkLayout lay = ResolveChunkLayout(opt, n);
  const std::vector<ChunkRange> chunks = ChunksFor(opt, n);
  const int C = int(chunks.size());
  const bool with_scale = !setup.metric;
  fs::create_directories(setup.work_dir);
  nlohmann::json rep;
  rep["chunk_size"] = lay.size;
  rep["overlap"] = lay.overlap;
  rep["alignment"] = with_scale ? "Sim(3)" : "SE(3)";
  rep["chunks"] = nlohmann::json::array();
  // How long the units took and whether they were found done: not part of the result.
  rep["timing"] = {{"chunks", nlohmann::json::array()}, {"loop_chunks", nlohmann::json::object()}};

  // ---- chunks, solved a few at a time (each on its own is independent of the others), and
  // the retrieval index for the loops beside them -----------------------------------------
  const bool find_loops = opt.loops && C >= 2;
  RetrievalIndex index;
  std::vector<UnitResult> solved(C);
  {
    Progress progress("chunks", C);
    // The retrieval index first: it is one long job, best run beside the chunks. Then the even
    // chunks, which share no frame, and the odd ones, which find what a core keeps per frame
    // (the classical core's features) done by both neighbours.
    std::vector<int> order;
    for (int c = 0; c < C; c += 2) order.push_back(c);
    for (int c = 1; c < C; c += 2) order.push_back(c);
    const int jobs = C + (find_loops ? 1 : 0);
    RunJobs(jobs, setup.workers, setup.threads_each, [&](int k) {
      Progress::ThrowIfInterrupted("the chunked reconstruction");
      if (find_loops && k == 0) {
        index = BuildRetrievalIndex(frames, opt);
        return;
      }
      const int c = order[k - (find_loops ? 1 : 0)];
      solved[c] = EnsureUnit(ChunkDir(setup, c), frames, Range(chunks[c].begin, chunks[c].end), ChunkUnitKind::kChunk, solve);
      progress.Tick();
    });
    progress.Done();
  }

  // ---- each chunk joined to the one before -------------------------------------------------
  std::vector<Sim3> world_from_chunk(C);
  std::vector<PoseGraphEdge> edges;
  std::vector<std::vector<char>> registered(C);
  std::vector<std::vector<Pose>> chunk_poses(C);
  ChunkCache cache(setup.work_dir);
  for (int c = 0; c < C; ++c) {
    const Prediction& pred = cache.Get(c);
    for (const auto& f : pred.frames) registered[c].push_back(f.registered), chunk_poses[c].push_back(f.pose);
    nlohmann::json core_report = solved[c].report;
    core_report.erase("seconds_unit");
    nlohmann::json cj = {{"index", c}, {"begin", chunks[c].begin}, {"end", chunks[c].end}, {"registered", pred.NumRegistered()},
                         {"core_report", core_report}};
    rep["timing"]["chunks"].push_back({{"seconds", solved[c].seconds}, {"reused", solved[c].reused}});
    if (c > 0) {
      const std::vector<int> shared = Range(chunks[c].begin, chunks[c - 1].end);
      const ChunkFit fit = AlignChunks(cache.Get(c - 1), pred, NamesOf(frames, shared), with_scale, opt);
      if (!fit.ok)
        Fail("chunks " + std::to_string(c - 1) + " and " + std::to_string(c) + " (frames " + frames[chunks[c].begin].name + " to " +
                 frames[chunks[c - 1].end - 1].name + ")",
             "cannot be joined: " + fit.why, "raise --overlap, or give the core more to work with on these frames");
      world_from_chunk[c] = world_from_chunk[c - 1] * fit.b_to_a;
      PoseGraphEdge e;
      e.a = c - 1, e.b = c, e.b_to_a = fit.b_to_a, e.length = std::max(fit.median_depth, 1e-9);
      edges.push_back(e);
      cj["fit_to_previous"] = FitJson(fit);
    }
    rep["chunks"].push_back(cj);
  }

  // ---- loops -------------------------------------------------------------------------------
  rep["loops"] = nlohmann::json::array();
  int accepted = 0;
  if (find_loops) {
    const auto candidates = FindLoopCandidates(index, opt.loop_candidates, lay.loop_min_gap, lay.loop_nms, opt.loop_min_similarity, 0);
    Progress lp("loop candidates", int(candidates.size()));
    std::set<std::pair<int, int>> loops_between;
    std::vector<int> loops_of_chunk(C, 0);
    RetrievalFeatures probe_features(frames, opt);
    // A candidate's chunks and its two ends (the frames around each end within its chunk).
    struct Ends {
      int A = 0, B = 0;
      std::vector<int> ei, ej;
    };
    auto ends_of = [&](const LoopCandidate& cand) {
      Ends e;
      e.A = ChunkOf(chunks, cand.i), e.B = ChunkOf(chunks, cand.j);
      auto end_of = [&](int centre, int c) {
        std::vector<int> v;
        for (int k = std::max(chunks[c].begin, centre - opt.loop_context); k <= std::min(chunks[c].end - 1, centre + opt.loop_context); ++k) v.push_back(k);
        return v;
      };
      e.ei = end_of(cand.i, e.A), e.ej = end_of(cand.j, e.B);
      return e;
    };
    // Which candidates are worth a loop chunk: the strongest first, one accepted loop per chunk
    // pair, none between neighbouring chunks (their overlap joins them already), and a few per
    // chunk. "" when the candidate goes on to the checks.
    auto reason_to_skip = [&](const Ends& e) -> std::string {
      const std::pair<int, int> chunk_pair{std::min(e.A, e.B), std::max(e.A, e.B)};
      if (e.A == e.B) return "both ends lie in one chunk";
      if (std::abs(e.A - e.B) == 1) return "the ends lie in neighbouring chunks, which their overlap already joins";
      if (loops_between.count(chunk_pair)) return "these two chunks are already joined by a stronger loop";
      if (loops_of_chunk[e.A] >= opt.loop_max_per_chunk || loops_of_chunk[e.B] >= opt.loop_max_per_chunk)
        return "chunk " + std::to_string(loops_of_chunk[e.A] >= opt.loop_max_per_chunk ? e.A : e.B) + " already has " +
               std::to_string(opt.loop_max_per_chunk) + " loops (--Chunks.loop_max_per_chunk)";
      return "";
    };
    // The cheap check before a loop chunk: do the two ends match at all? Up to six frames spread
    // over each end (the centre among them). Kept per candidate, since a candidate may be probed
    // ahead of its turn.
    std::map<int, int> probed;
    auto probe_inliers = [&](int k, const Ends& e) {
      if (auto it = probed.find(k); it != probed.end()) return it->second;
      auto probes = [&](const std::vector<int>& end, int centre) {
        std::vector<int> out = {centre};
        const int stride = std::max(1, int(end.size() + 4) / 5);
        for (size_t q = 0; q < end.size(); q += stride)
          if (end[q] != centre) out.push_back(end[q]);
        return out;
      };
      return probed[k] = TwoViewInliers(probes(e.ei, candidates[k].i), probes(e.ej, candidates[k].j), probe_features);
    };
    auto loop_dir = [&](const LoopCandidate& cand) { return setup.work_dir + "/" + Stem("loop", cand.i, cand.j); };
    auto loop_frames_of = [](const Ends& e) {
      std::vector<int> v = e.ei;
      v.insert(v.end(), e.ej.begin(), e.ej.end());
      return v;
    };
    // With several workers, the loop chunk of candidate k is solved together with those of the
    // next candidates that would need one if k were rejected (each is the same whoever solves it,
    // and the decisions below still go one by one, in order); a guess that k's acceptance makes
    // wrong only costs the time of that worker.
    auto finished = [&](int k) {
      return StateOf(loop_dir(candidates[k]), NamesOf(frames, loop_frames_of(ends_of(candidates[k])))) != UnitState::kTodo;
    };
    auto solve_ahead = [&](int k) {
      if (finished(k)) return;
      std::vector<int> group = {k};
      for (int q = k + 1; q < int(candidates.size()) && int(group.size()) < setup.workers && q <= k + 4 * setup.workers; ++q) {
        if (finished(q)) continue;
        const Ends e = ends_of(candidates[q]);
        if (!reason_to_skip(e).empty()) continue;
        if (opt.loop_min_inliers > 0 && probe_inliers(q, e) < opt.loop_min_inliers) continue;
        group.push_back(q);
      }
      RunJobs(int(group.size()), setup.workers, setup.threads_each, [&](int g) {
        const LoopCandidate& cand = candidates[group[g]];
        try {
          EnsureUnit(loop_dir(cand), frames, loop_frames_of(ends_of(cand)), ChunkUnitKind::kLoop, solve);
        } catch (const UnitUnsolved&) {
          // Its failed.txt gives the answer when the candidate's turn comes.
        }
      });
    };
    for (int k = 0; k < int(candidates.size()); ++k) {
      const LoopCandidate& cand = candidates[k];
      Progress::ThrowIfInterrupted("the loop verification");
      nlohmann::json lj = {{"i", cand.i}, {"j", cand.j}, {"frame_i", frames[cand.i].name}, {"frame_j", frames[cand.j].name},
                           {"similarity", cand.similarity}, {"normalised_similarity", cand.normalised}};
      const Ends ends = ends_of(cand);
      const int A = ends.A, B = ends.B;
      const std::vector<int>& ei = ends.ei;
      const std::vector<int>& ej = ends.ej;
      const std::pair<int, int> chunk_pair{std::min(A, B), std::max(A, B)};
      std::string reason = reason_to_skip(ends);
      if (reason.empty() && opt.loop_min_inliers > 0) {
        const int inliers = probe_inliers(k, ends);
        lj["two_view_inliers"] = inliers;
        if (inliers < opt.loop_min_inliers)
          reason = "the two frames share " + std::to_string(inliers) + " verified matches (< " + std::to_string(opt.loop_min_inliers) + ")";
      }
      PoseGraphEdge edge;
      Prediction L;
      if (reason.empty()) {
        const std::string dir = loop_dir(cand);
        if (setup.workers > 1) solve_ahead(k);
        try {
          rep["timing"]["loop_chunks"][Stem("loop", cand.i, cand.j)] = EnsureUnit(dir, frames, loop_frames_of(ends), ChunkUnitKind::kLoop, solve).seconds;
          L = ReadPrediction(dir);
        } catch (const UnitUnsolved& e) {
          // A loop chunk the core cannot solve is a rejected loop, not a failed run.
          reason = std::string("the core could not solve the loop chunk (") + e.what() + ")";
        }
      }
      if (reason.empty()) {
        std::vector<int> li, lj_local;
        for (size_t k = 0; k < ei.size(); ++k) li.push_back(int(k));
        for (size_t k = 0; k < ej.size(); ++k) lj_local.push_back(int(ei.size() + k));
        int reg_i = 0, reg_j = 0;
        for (int k : li) reg_i += L.frames[k].registered;
        for (int k : lj_local) reg_j += L.frames[k].registered;
        // Do the two ends see one place? Pointmaps: depth-consistent reprojection of the two
        // centre frames; sparse cores: 3D points observed from both ends.
        const int ci = int(std::find(ei.begin(), ei.end(), cand.i) - ei.begin()), cj = int(ei.size() + (std::find(ej.begin(), ej.end(), cand.j) - ej.begin()));
        const double overlap = PointmapOverlap(L.frames[ci], L.frames[cj]);
        const int shared_points = overlap < 0 ? SharedTrackPoints(L, li, lj_local) : -1;
        lj["registered_ends"] = {reg_i, reg_j};
        if (overlap >= 0) lj["overlap"] = overlap;
        else lj["shared_points"] = shared_points;
        if (reg_i < 2 || reg_j < 2) {
          reason = "the core did not place both ends together (" + std::to_string(reg_i) + " and " + std::to_string(reg_j) + " frames registered)";
        } else if (overlap >= 0 ? overlap < opt.loop_min_overlap : shared_points < 30) {
          char b[160];
          if (overlap >= 0) std::snprintf(b, sizeof b, "the ends do not see one place (overlap %.3f < %.3f)", overlap, opt.loop_min_overlap);
          else std::snprintf(b, sizeof b, "the ends share %d 3D points (< 30)", shared_points);
          reason = b;
        } else {
          const ChunkFit fa = AlignChunks(cache.Get(A), L, NamesOf(frames, ei), with_scale, opt);
          const ChunkFit fb = AlignChunks(cache.Get(B), L, NamesOf(frames, ej), with_scale, opt);
          lj["fit_i"] = FitJson(fa);
          lj["fit_j"] = FitJson(fb);
          const double worst = std::max(fa.RelativeResidual(), fb.RelativeResidual());
          if (!fa.ok || !fb.ok) {
            reason = "a loop end cannot be aligned with its chunk: " + (fa.ok ? fb.why : fa.why);
          } else if (worst > opt.loop_max_residual) {
            char b[160];
            std::snprintf(b, sizeof b, "a loop end disagrees with its chunk (median residual %.4f > %.4f of the depth)", worst, opt.loop_max_residual);
            reason = b;
          } else {
            edge.a = A, edge.b = B;
            edge.b_to_a = fa.b_to_a * fb.b_to_a.Inverse();  // chunk B -> loop chunk -> chunk A
            edge.length = std::max(fa.median_depth, 1e-9);
            edge.robust = true;
          }
        }
      }
      lj["chunks"] = {A, B};
      lj["accepted"] = reason.empty();
      if (!reason.empty()) lj["reason"] = reason;
      if (reason.empty()) {
        lj["edge"] = int(edges.size());
        edges.push_back(edge);
        ++accepted;
        loops_between.insert(chunk_pair);
        ++loops_of_chunk[A];
        ++loops_of_chunk[B];
      }
      rep["loops"].push_back(lj);
      lp.Tick();
    }
    lp.Done();
  }

  // ---- pose graph --------------------------------------------------------------------------
  nlohmann::json pg = {{"edges", edges.size()}, {"loop_edges", accepted}};
  if (accepted > 0) {
    PoseGraphOptions po;
    po.with_scale = with_scale;
    const PoseGraphResult r = SolvePoseGraph(world_from_chunk, edges, po);
    world_from_chunk = r.world_from_chunk;
    pg["iterations"] = r.iterations;
    pg["edge_error_before"] = r.edge_error_before;
    pg["edge_error_after"] = r.edge_error_after;
  }
  rep["pose_graph"] = pg;
  rep["world_from_chunk"] = nlohmann::json::array();
  for (const auto& w : world_from_chunk) {
    nlohmann::json m = nlohmann::json::array();
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) m.push_back(w.s * w.R(r, k));
    rep["world_from_chunk"].push_back({{"scale", w.s}, {"sR", m}, {"t", {w.t.x(), w.t.y(), w.t.z()}}});
  }

  // ---- one prediction, written frame by frame ----------------------------------------------
  // Each frame comes from the chunk that holds it farthest from an edge among those that
  // registered it; its map is scaled into the common frame (a similarity scales camera
  // coordinates too) and written at once.
  const std::vector<int> owner = OwnerChunks(chunks, n, [&](int c, int f) { return registered[c][f - chunks[c].begin] != 0; });
  Prediction out;
  std::vector<int> loaded_sparse(C, 0);
  bool any_sparse = false;
  fs::create_directories(setup.out_dir);
  for (int f = 0; f < n; ++f) {
    FramePrediction fp;
    fp.name = frames[f].name;
    fp.original_width = frames[f].width;
    fp.original_height = frames[f].height;
    const int c = owner[f];
    if (c >= 0) {
      const Prediction& P = cache.Get(c);
      const Sim3& W = world_from_chunk[c];
      if (out.core.empty()) {
        out.core = P.core;
        out.scale_is_metric = P.scale_is_metric;
      }
      const FramePrediction& src = P.frames[f - chunks[c].begin];
      fp.registered = true;
      fp.intrinsics = src.intrinsics;
      fp.original_width = src.original_width;
      fp.original_height = src.original_height;
      // The pose: the estimates of every chunk that registered the frame, in the common frame,
      // averaged with weights that grow away from each chunk's edges (rotations by their chordal
      // mean), so a frame in an overlap is not left to one chunk's noise.
      Eigen::Matrix3d Rsum = Eigen::Matrix3d::Zero();
      Eigen::Vector3d tsum = Eigen::Vector3d::Zero();
      double wsum = 0;
      for (int d = 0; d < C; ++d) {
        if (f < chunks[d].begin || f >= chunks[d].end || !registered[d][f - chunks[d].begin]) continue;
        const Pose q = MovePose(world_from_chunk[d], chunk_poses[d][f - chunks[d].begin]);
        const double w = 1.0 + std::min(f - chunks[d].begin, chunks[d].end - 1 - f);
        Rsum += w * q.R;
        tsum += w * q.t;
        wsum += w;
      }
      fp.pose.R = NearestRotation(Rsum);
      fp.pose.t = tsum / wsum;
      if (!src.points.empty()) {
        char stem[32];
        std::snprintf(stem, sizeof stem, "%05d", f);
        fp.points_path = setup.out_dir + "/" + stem + ".points.npy";
        fp.confidence_path = setup.out_dir + "/" + stem + ".conf.npy";
        cv::Mat pts = src.points * W.s;
        WriteMatNpy(fp.points_path, pts);
        WriteMatNpy(fp.confidence_path, src.confidence);
      }
      // The chunk's sparse points, observed in the frames it gives the result (once per chunk).
      if (!loaded_sparse[c] && !P.sparse.Empty()) {
        loaded_sparse[c] = 1;
        any_sparse = true;
        out.sparse.keypoints.resize(n);
        for (const auto& sp : P.sparse.points) {
          SparsePoint q = sp;
          q.track.clear();
          for (const auto& te : sp.track) {
            const int g = chunks[c].begin + te.frame;
            if (owner[g] == c) q.track.push_back({g, te.keypoint});
          }
          if (q.track.size() < 2) continue;
          q.xyz = W(sp.xyz);
          out.sparse.points.push_back(std::move(q));
        }
        for (int g = chunks[c].begin; g < chunks[c].end; ++g)
          if (owner[g] == c && size_t(g - chunks[c].begin) < P.sparse.keypoints.size()) out.sparse.keypoints[g] = P.sparse.keypoints[g - chunks[c].begin];
      }
    }
    out.frames.push_back(std::move(fp));
  }
  if (out.core.empty()) Fail(setup.work_dir, "no chunk registered any frame", "check the input frames");
  if (any_sparse) out.sparse.keypoints.resize(n);
  // The scene scale of the first chunk (the gauge): metric for a metric core.
  out.metric_scale = cache.Get(0).metric_scale;
  WritePrediction(setup.out_dir, out, /*reference_maps=*/true);
  rep["frame_chunk"] = owner;
  rep["registered"] = out.NumRegistered();
  rep["loops_accepted"] = accepted;
  rep["loops_rejected"] = int(rep["loops"].size()) - accepted;
  return rep;
}

}  // namespace dage
