#include "base/progress.h"

#include <unistd.h>

#include <cstdio>

#include "base/error.h"
#include "base/fault.h"

namespace dage {
namespace {
std::atomic<bool> g_enabled{false};
bool IsTty() { return ::isatty(2) == 1; }
}  // namespace

std::atomic<bool> g_interrupt{false};

void Progress::SetEnabled(bool on) { g_enabled = on; }
bool Progress::Enabled() { return g_enabled; }
void Progress::RequestInterrupt() { g_interrupt = true; }
bool Progress::InterruptRequested() { return g_interrupt; }
void Progress::ThrowIfInterrupted(const std::string& where) {
  if (g_interrupt) throw Error("interrupted during " + where + "; finished stages are kept, re-run the same command to resume");
}

Progress::Progress(std::string label, int total) : label_(std::move(label)), total_(total) {
  start_ = last_print_ = std::chrono::steady_clock::now();
}

Progress::~Progress() {
  if (!finished_) Done();
}

void Progress::Tick(int n) {
  const int done = done_ += n;
  FaultPoint("frame", done);
  FaultPoint(label_, done);
  if (!g_enabled) return;
  std::lock_guard<std::mutex> lock(mu_);
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (since < (IsTty() ? 0.2 : 10.0)) return;
  last_print_ = now;
  Print(false);
}

void Progress::Done() {
  if (finished_) return;
  finished_ = true;
  if (!g_enabled) return;
  std::lock_guard<std::mutex> lock(mu_);
  Print(true);
}

void Progress::Print(bool final) {
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const int d = done_;
  char eta[32] = "";
  if (total_ > 0 && d > 0 && d < total_) std::snprintf(eta, sizeof eta, " ETA %.0fs", el / d * (total_ - d));
  if (IsTty()) {
    const int width = 30;
    const int fill = total_ > 0 ? std::min(width, d * width / total_) : 0;
    std::fprintf(stderr, "\r%-8s [%.*s%*s] %d/%d %.1fs%s\033[K", label_.c_str(), fill, "##############################", width - fill, "", d,
                 total_, el, eta);
    if (final) std::fputc('\n', stderr);
  } else {
    std::fprintf(stderr, "%s: %d/%d done, %.1fs%s\n", label_.c_str(), d, total_, el, eta);
  }
  std::fflush(stderr);
}

}  // namespace dage
