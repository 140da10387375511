// The foundations: the job pool, atomic files written from several threads.
#include <gtest/gtest.h>
#include <omp.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <stdexcept>
#include <thread>
#include <vector>

#include "base/atomic_file.h"
#include "base/job_pool.h"
#include "test_util.h"

namespace dage {
namespace {

TEST(JobPool, RunsEveryJobOnceAndNoMoreAtATimeThanItsWorkers) {
  std::vector<std::atomic<int>> runs(40);
  std::atomic<int> running{0}, most{0};
  std::atomic<int> omp_team{0};
  RunJobs(40, 3, 1, [&](int k) {
    const int now = ++running;
    for (int m = most; now > m && !most.compare_exchange_weak(m, now);) {
    }
    omp_team = std::max(omp_team.load(), omp_get_max_threads());
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    ++runs[k];
    --running;
  });
  for (int k = 0; k < 40; ++k) EXPECT_EQ(runs[k], 1) << k;
  EXPECT_LE(most, 3);
  EXPECT_GE(most, 2) << "the jobs did not run side by side";
  EXPECT_EQ(omp_team, 1) << "a worker's OpenMP regions use threads_each threads";
}

TEST(JobPool, RethrowsTheFailureOfTheLowestIndexAndStartsNothingAfterIt) {
  std::atomic<int> started{0};
  try {
    RunJobs(1000, 2, 0, [&](int k) {
      ++started;
      if (k == 5 || k == 6) throw std::runtime_error("job " + std::to_string(k));
    });
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "job 5");
  }
  EXPECT_LT(started, 20);
}

TEST(JobPool, OneWorkerRunsTheJobsInOrderInTheCallingThread) {
  std::vector<int> order;
  const auto caller = std::this_thread::get_id();
  bool same_thread = true;
  RunJobs(5, 1, 0, [&](int k) {
    order.push_back(k);
    same_thread &= std::this_thread::get_id() == caller;
  });
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_TRUE(same_thread);
}

// Threads of one process writing the same file at once (two chunks extracting a shared frame's
// features): every write succeeds and the file is always one writer's contents, whole.
TEST(AtomicFile, ThreadsWritingOnePathAtOnceEachCommitAWholeFile) {
  test::TempDir t("atomic-threads");
  const std::string path = t / "shared.bin";
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int w = 0; w < 8; ++w)
    threads.emplace_back([&, w] {
      for (int k = 0; k < 50; ++k) {
        try {
          WriteFileAtomically(path, std::string(4096, char('a' + w)));
        } catch (...) {
          ++failures;
        }
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures, 0);
  const std::string got = ReadFile(path);
  ASSERT_EQ(got.size(), 4096u);
  EXPECT_EQ(got, std::string(4096, got[0]));
  int leftovers = 0;
  for (const auto& e : std::filesystem::directory_iterator(t.path())) leftovers += e.path().filename() != "shared.bin";
  EXPECT_EQ(leftovers, 0) << "temporaries left behind";
}

}  // namespace
}  // namespace dage
