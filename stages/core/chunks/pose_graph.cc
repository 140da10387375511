#include "stages/core/chunks/pose_graph.h"

#include <ceres/ceres.h>

#include <Eigen/Geometry>
#include <cmath>

namespace dage {
namespace {

// Residual of x_a = S_ab(x_b) under world-from-chunk W_a, W_b: E = W_a^-1 W_b S_ab^-1 maps chunk
// a onto itself and is the identity when the graph agrees with the edge.
struct EdgeCost {
  Eigen::Quaterniond q_meas_inv;
  Eigen::Vector3d t_meas_inv;
  double s_meas_inv, inv_length, sqrt_weight;

  EdgeCost(const PoseGraphEdge& e) : inv_length(1.0 / e.length), sqrt_weight(std::sqrt(e.weight)) {
    const Sim3 inv = e.b_to_a.Inverse();
    q_meas_inv = Eigen::Quaterniond(inv.R);
    t_meas_inv = inv.t;
    s_meas_inv = inv.s;
  }

  template <class T>
  bool operator()(const T* qa, const T* ta, const T* la, const T* qb, const T* tb, const T* lb, T* r) const {
    using Q = Eigen::Quaternion<T>;
    using V = Eigen::Matrix<T, 3, 1>;
    const Q Qa(qa[3], qa[0], qa[1], qa[2]), Qb(qb[3], qb[0], qb[1], qb[2]);
    const V Ta(ta[0], ta[1], ta[2]), Tb(tb[0], tb[1], tb[2]);
    // X = W_a^-1 W_b.
    const T sX = ceres::exp(lb[0] - la[0]);
    const Q RX = Qa.conjugate() * Qb;
    const V tX = ceres::exp(-la[0]) * (Qa.conjugate() * (Tb - Ta));
    // E = X S^-1.
    const Q qm = q_meas_inv.cast<T>();
    const Q RE = RX * qm;
    const V tE = sX * (RX * t_meas_inv.cast<T>()) + tX;
    const T lE = (lb[0] - la[0]) + T(std::log(s_meas_inv));
    // Small-angle rotation vector of RE (sign chosen so w >= 0).
    const T sign = RE.w() < T(0) ? T(-1) : T(1);
    r[0] = T(2) * sign * RE.x() * sqrt_weight;
    r[1] = T(2) * sign * RE.y() * sqrt_weight;
    r[2] = T(2) * sign * RE.z() * sqrt_weight;
    r[3] = lE * sqrt_weight;
    for (int k = 0; k < 3; ++k) r[4 + k] = tE[k] * T(inv_length) * sqrt_weight;
    return true;
  }
};

struct Block {
  double q[4];  // x y z w (Eigen's storage order)
  double t[3];
  double log_s[1];
};

Block ToBlock(const Sim3& s) {
  Block b;
  const Eigen::Quaterniond q(s.R);
  b.q[0] = q.x(), b.q[1] = q.y(), b.q[2] = q.z(), b.q[3] = q.w();
  for (int k = 0; k < 3; ++k) b.t[k] = s.t[k];
  b.log_s[0] = std::log(s.s);
  return b;
}

Sim3 FromBlock(const Block& b) {
  Sim3 s;
  s.R = Eigen::Quaterniond(b.q[3], b.q[0], b.q[1], b.q[2]).normalized().toRotationMatrix();
  s.t = Eigen::Vector3d(b.t[0], b.t[1], b.t[2]);
  s.s = std::exp(b.log_s[0]);
  return s;
}

}  // namespace

double EdgeError(const Sim3& wa, const Sim3& wb, const PoseGraphEdge& e) {
  const Block A = ToBlock(wa), B = ToBlock(wb);
  EdgeCost c(e);
  c.sqrt_weight = 1.0;
  double r[7];
  c(A.q, A.t, A.log_s, B.q, B.t, B.log_s, r);
  double n = 0;
  for (double x : r) n += x * x;
  return std::sqrt(n);
}

PoseGraphResult SolvePoseGraph(const std::vector<Sim3>& initial, const std::vector<PoseGraphEdge>& edges, const PoseGraphOptions& opt) {
  PoseGraphResult out;
  for (const auto& e : edges) out.edge_error_before.push_back(EdgeError(initial[e.a], initial[e.b], e));
  std::vector<Block> blocks;
  for (const auto& s : initial) blocks.push_back(ToBlock(s));
  ceres::Problem problem;
  for (const auto& e : edges) {
    auto* cost = new ceres::AutoDiffCostFunction<EdgeCost, 7, 4, 3, 1, 4, 3, 1>(new EdgeCost(e));
    ceres::LossFunction* loss = e.robust ? new ceres::HuberLoss(opt.huber_delta) : nullptr;
    Block &A = blocks[e.a], &B = blocks[e.b];
    problem.AddResidualBlock(cost, loss, A.q, A.t, A.log_s, B.q, B.t, B.log_s);
  }
  for (size_t c = 0; c < blocks.size(); ++c) {
    if (!problem.HasParameterBlock(blocks[c].q)) continue;
    problem.SetManifold(blocks[c].q, new ceres::EigenQuaternionManifold);
    if (!opt.with_scale) problem.SetParameterBlockConstant(blocks[c].log_s);
  }
  if (!blocks.empty() && problem.HasParameterBlock(blocks[0].q)) {
    problem.SetParameterBlockConstant(blocks[0].q);
    problem.SetParameterBlockConstant(blocks[0].t);
    problem.SetParameterBlockConstant(blocks[0].log_s);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = opt.max_iterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  if (!edges.empty()) ceres::Solve(so, &problem, &summary);
  out.iterations = int(summary.iterations.size());
  for (const auto& b : blocks) out.world_from_chunk.push_back(FromBlock(b));
  for (const auto& e : edges) out.edge_error_after.push_back(EdgeError(out.world_from_chunk[e.a], out.world_from_chunk[e.b], e));
  return out;
}

}  // namespace dage
