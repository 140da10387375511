#include "stages/core/dage/focal_shift.h"

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <unsupported/Eigen/NonLinearOptimization>
#include <vector>

namespace dage::net {
namespace {

struct Problem {
  const std::vector<float>& uv;
  const std::vector<float>& xyz;
  float fixed_focal = 0;  // > 0: solve_optimal_shift (the focal is given), else the focal is optimal per shift
  size_t m() const { return uv.size() / 2; }
  // Residuals f * xy / (z + shift) - uv with the optimal f for this shift (float64, as numpy
  // promotes the float32 inputs against the float64 shift).
  void Residuals(double shift, std::vector<double>& r) const {
    const size_t M = m();
    r.resize(2 * M);
    double num = 0, den = 0;
    for (size_t i = 0; i < M; ++i) {
      const double z = double(xyz[3 * i + 2]) + shift;
      const double px = double(xyz[3 * i]) / z, py = double(xyz[3 * i + 1]) / z;
      r[2 * i] = px, r[2 * i + 1] = py;
      num += px * uv[2 * i] + py * uv[2 * i + 1];
      den += px * px + py * py;
    }
    // A given focal is a float32 scalar against float64 arrays in numpy: promoted exactly.
    const double f = fixed_focal > 0 ? double(fixed_focal) : num / den;
    for (size_t i = 0; i < 2 * M; ++i) r[i] = f * r[i] - double(uv[i]);
  }
};

// The residual function as MINPACK's lmdif sees it, for Eigen's port of MINPACK
// (unsupported/Eigen/NonLinearOptimization). df is lmdif's fdjac2: a forward difference with step
// sqrt(epsfcn)*|x| (sqrt(epsfcn) at x = 0) from the residuals already computed at x, counted as
// one evaluation, so the evaluation budget means what scipy's max_nfev means.
struct LmdifFunctor {
  using Scalar = double;
  enum { InputsAtCompileTime = Eigen::Dynamic, ValuesAtCompileTime = Eigen::Dynamic };
  using InputType = Eigen::VectorXd;
  using ValueType = Eigen::VectorXd;
  using JacobianType = Eigen::MatrixXd;

  const Problem& prob;
  double eps;  // sqrt(max(epsfcn, machine epsilon))
  mutable std::vector<double> buf;
  mutable Eigen::VectorXd last_x, last_f;

  int inputs() const { return 1; }
  int values() const { return int(2 * prob.m()); }
  int operator()(const Eigen::VectorXd& x, Eigen::VectorXd& f) const {
    prob.Residuals(x[0], buf);
    f = Eigen::Map<const Eigen::VectorXd>(buf.data(), Eigen::Index(buf.size()));
    last_x = x;
    last_f = f;
    return 0;
  }
  int df(const Eigen::VectorXd& x, Eigen::MatrixXd& jac) const {
    // lmder calls df right after evaluating f at x (the start or an accepted step).
    Eigen::VectorXd f0 = (last_x.size() == 1 && last_x[0] == x[0]) ? last_f : Eigen::VectorXd();
    if (f0.size() == 0) (*this)(x, f0);
    double h = eps * std::fabs(x[0]);
    if (h == 0) h = eps;
    Eigen::VectorXd xh = x, fh;
    xh[0] = x[0] + h;
    (*this)(xh, fh);
    jac.resize(f0.size(), 1);
    jac.col(0) = (fh - f0) / h;
    return 1;
  }
};

}  // namespace

namespace {
// scipy.optimize.least_squares(fn, x0=0, ftol=1e-3, method='lm') as MoGe calls it.
double SolveShiftLm(const Problem& prob, int* evaluations) {
  // MINPACK lmdif with xtol = gtol = 1e-8, epsfcn = machine epsilon,
  // factor 100, diag = 1 / x_scale = 1 (external scaling) and max_nfev = 100 n (n + 1) = 200.
  LmdifFunctor fn{prob, std::sqrt(std::numeric_limits<double>::epsilon()), {}, {}, {}};
  Eigen::LevenbergMarquardt<LmdifFunctor> lm(fn);
  lm.parameters.ftol = 1e-3;
  lm.parameters.xtol = 1e-8;
  lm.parameters.gtol = 1e-8;
  lm.parameters.factor = 100.0;
  lm.parameters.maxfev = 200;
  lm.parameters.epsfcn = std::numeric_limits<double>::epsilon();
  lm.useExternalScaling = true;
  lm.diag = Eigen::VectorXd::Ones(1);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(1);
  lm.minimize(x);
  *evaluations = int(lm.nfev);
  return x[0];
}
}  // namespace

FocalShift SolveFocalShift(const std::vector<float>& uv, const std::vector<float>& xyz) {
  FocalShift out;
  const Problem prob{uv, xyz};
  if (prob.m() == 0) return out;
  out.shift = SolveShiftLm(prob, &out.evaluations);
  // The official code casts the shift to float32 and recomputes the focal from float32 terms.
  const float s32 = float(out.shift);
  double numd = 0, dend = 0;
  for (size_t i = 0; i < prob.m(); ++i) {
    const float z = xyz[3 * i + 2] + s32;
    const float px = xyz[3 * i] / z, py = xyz[3 * i + 1] / z;
    numd += double(px * uv[2 * i]) + double(py * uv[2 * i + 1]);
    dend += double(px * px) + double(py * py);
  }
  out.shift = s32;
  out.focal = numd / dend;
  return out;
}

FocalShift SolveShift(const std::vector<float>& uv, const std::vector<float>& xyz, float focal) {
  FocalShift out;
  out.focal = focal;
  const Problem prob{uv, xyz, focal};
  if (prob.m() == 0 || !(focal > 0)) return out;
  // MoGe's solve_optimal_shift returns the shift as float32.
  out.shift = float(SolveShiftLm(prob, &out.evaluations));
  return out;
}

void NormalisedIntrinsics(double focal, double aspect, double* fx, double* fy) {
  const double d = std::pow(1 + aspect * aspect, 0.5);
  *fx = focal / 2 * d / aspect;
  *fy = focal / 2 * d;
}

}  // namespace dage::net
