// Independent jobs on a few threads at once: units of work that each run their own OpenMP loops
// (a chunk of a long sequence solved by the core), where one job alone leaves cores idle in its
// serial parts.
#pragma once
#include <functional>

namespace dage {

// Runs job(0) .. job(n-1), at most `workers` at a time, started in index order. Each worker's
// OpenMP regions use `threads_each` threads (<= 0: unchanged). With one worker the jobs run in
// the calling thread, one after the other. After a job throws no further job starts; the
// exception of the lowest failed index is rethrown once the running jobs have ended.
void RunJobs(int n, int workers, int threads_each, const std::function<void(int)>& job);

}  // namespace dage
