#include "stages/core/dage/focal_shift.h"

#include <cmath>
#include <limits>

namespace dage::net {
namespace {

struct Problem {
  const std::vector<float>& uv;
  const std::vector<float>& xyz;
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
    const double f = num / den;
    for (size_t i = 0; i < 2 * M; ++i) r[i] = f * r[i] - double(uv[i]);
  }
};

double Norm(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s);
}

}  // namespace

FocalShift SolveFocalShift(const std::vector<float>& uv, const std::vector<float>& xyz) {
  FocalShift out;
  const Problem prob{uv, xyz};
  if (prob.m() == 0) return out;
  // MINPACK lmdif for one unknown: forward-difference Jacobian with step sqrt(eps)*|x|, trust
  // region delta = factor*|x| (factor 100, or 100 at x = 0), stop when both the actual and the
  // predicted relative reductions of the sum of squares are below ftol, or the step is below
  // xtol*|x|; at most 200 evaluations, as scipy's least_squares(method='lm') runs it.
  const double ftol = 1e-3, xtol = 1e-8, factor = 100.0;
  const double eps = std::sqrt(std::numeric_limits<double>::epsilon());
  const int max_evals = 200;
  double x = 0;
  std::vector<double> f, fp, ft;
  prob.Residuals(x, f);
  out.evaluations = 1;
  double fnorm = Norm(f);
  double delta = 0, par = 0;
  bool first = true, stop = false;
  while (!stop && out.evaluations < max_evals) {
    double h = eps * std::fabs(x);
    if (h == 0) h = eps;
    prob.Residuals(x + h, fp);
    ++out.evaluations;
    double jtj = 0, jtf = 0;
    for (size_t i = 0; i < f.size(); ++i) {
      const double j = (fp[i] - f[i]) / h;
      jtj += j * j;
      jtf += j * f[i];
    }
    const double jnorm = std::sqrt(jtj);
    if (first) {
      delta = factor * std::fabs(x);
      if (delta == 0) delta = factor;
      first = false;
    }
    if (jnorm == 0 || fnorm == 0) break;
    // gtol test (cosine of the angle between f and J) with MINPACK's default gtol = 1e-8.
    if (std::fabs(jtf) / (jnorm * fnorm) <= 1e-8) break;
    while (true) {
      // Levenberg-Marquardt step for one unknown: p = -J^T f / (J^T J + par); par = 0 when the
      // Gauss-Newton step lies inside the trust region, else |p| = delta.
      double p = -jtf / jtj;
      if (std::fabs(p) > 1.1 * delta) {
        par = std::fabs(jtf) / delta - jtj;
        p = -jtf / (jtj + par);
      } else {
        par = 0;
      }
      const double pnorm = std::fabs(p);
      prob.Residuals(x + p, ft);
      ++out.evaluations;
      const double fnorm1 = Norm(ft);
      const double actred = 0.1 * fnorm1 < fnorm ? 1 - (fnorm1 / fnorm) * (fnorm1 / fnorm) : -1;
      const double temp1 = jnorm * pnorm / fnorm, temp2 = std::sqrt(par) * pnorm / fnorm;
      const double prered = temp1 * temp1 + temp2 * temp2 / 0.5;
      const double dirder = -(temp1 * temp1 + temp2 * temp2);
      const double ratio = prered != 0 ? actred / prered : 0;
      if (ratio <= 0.25) {
        double temp = actred >= 0 ? 0.5 : 0.5 * dirder / (dirder + 0.5 * actred);
        if (0.1 * fnorm1 >= fnorm || temp < 0.1) temp = 0.1;
        delta = temp * std::min(delta, pnorm / 0.1);
        par /= temp;
      } else if (par == 0 || ratio >= 0.75) {
        delta = pnorm / 0.5;
        par *= 0.5;
      }
      bool accepted = false;
      if (ratio >= 1e-4) {
        x += p;
        f.swap(ft);
        fnorm = fnorm1;
        accepted = true;
      }
      const double xnorm = std::fabs(x);
      if ((std::fabs(actred) <= ftol && prered <= ftol && 0.5 * ratio <= 1) || delta <= xtol * xnorm || out.evaluations >= max_evals) {
        stop = true;
        break;
      }
      if (accepted) break;
    }
  }
  out.shift = x;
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

void NormalisedIntrinsics(double focal, double aspect, double* fx, double* fy) {
  const double d = std::pow(1 + aspect * aspect, 0.5);
  *fx = focal / 2 * d / aspect;
  *fy = focal / 2 * d;
}

}  // namespace dage::net
