// Progress for loops over frames or points: a bar with ETA on a terminal, a plain line at most
// every 10 s otherwise. Quiet when logging is at warn level and stderr is not a terminal.
#pragma once
#include <atomic>
#include <chrono>
#include <mutex>
#include <string>

namespace dage {

class Progress {
 public:
  Progress(std::string label, int total);
  ~Progress();
  void Tick(int n = 1);   // thread-safe
  void Done();
  static void SetEnabled(bool on);  // CLI: on for terminals or -v
  static bool Enabled();
  // Set from the SIGINT handler; long loops call ThrowIfInterrupted() at frame boundaries.
  static void RequestInterrupt();
  static bool InterruptRequested();
  static void ThrowIfInterrupted(const std::string& where);

 private:
  void Print(bool final);
  std::string label_;
  int total_;
  std::atomic<int> done_{0};
  std::chrono::steady_clock::time_point start_, last_print_;
  std::mutex mu_;
  bool finished_ = false;
};

}  // namespace dage
