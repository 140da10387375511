#include "base/fault.h"

#include <csignal>
#include <cstdlib>
#include <mutex>

namespace dage {
namespace {
struct FaultSpec {
  bool active = false;
  std::string stage, point;
  int count = -1;
};

const FaultSpec& Spec() {
  static const FaultSpec spec = [] {
    FaultSpec s;
    const char* env = std::getenv("DAGE_FAULT");
    if (!env || !*env) return s;
    const std::string v = env;
    const size_t colon = v.find(':');
    if (colon == std::string::npos) return s;
    s.stage = v.substr(0, colon);
    std::string rest = v.substr(colon + 1);
    const size_t eq = rest.find('=');
    if (eq != std::string::npos) {
      s.count = std::atoi(rest.c_str() + eq + 1);
      rest = rest.substr(0, eq);
    }
    s.point = rest;
    s.active = true;
    return s;
  }();
  return spec;
}

std::mutex g_mu;
std::string g_stage;
}  // namespace

void SetFaultStage(const std::string& stage) {
  std::lock_guard<std::mutex> lock(g_mu);
  g_stage = stage;
}

void FaultPoint(const std::string& point, int count) {
  const FaultSpec& s = Spec();
  if (!s.active) return;
  std::lock_guard<std::mutex> lock(g_mu);
  if (g_stage != s.stage || point != s.point) return;
  if (s.count >= 0 && count != s.count) return;
  std::raise(SIGKILL);
}

}  // namespace dage
