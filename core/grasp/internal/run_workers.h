#pragma once
// A fork-join of a few threads for the core's parallel passes (the plan's search
// and first bounds, batch evaluation).

#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace grasp::internal {

// Runs fn(worker) on `threads` workers (worker 0 on the calling thread) and
// rethrows the first exception once all have finished: one escaping a thread
// of its own would terminate the process.
template <typename Fn>
void RunWorkers(int threads, Fn&& fn) {
  if (threads <= 1) {
    fn(0);
    return;
  }
  std::exception_ptr error;
  std::mutex error_mutex;
  auto guarded = [&](int worker) {
    try {
      fn(worker);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  };
  {
    // jthreads join on destruction: a thread that fails to start (its
    // std::system_error propagates) leaves the started ones joined, not
    // destroyed while running.
    std::vector<std::jthread> pool;
    pool.reserve(static_cast<std::size_t>(threads - 1));
    for (int w = 1; w < threads; ++w) pool.emplace_back(guarded, w);
    guarded(0);
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace grasp::internal
