// The worker-thread count the user asked for (--threads), for every library that keeps its own
// pool: OpenMP and OpenCV are set where it is given, libtorch where the network runs.
#pragma once

namespace dage {

// n <= 0: all cores (each library's default).
void SetWorkerThreads(int n);
int WorkerThreads();

// The CPUs this process may run on (its affinity mask; at least 1).
int UsableCpuCount();

}  // namespace dage
