#pragma once
// A fixed pool of worker threads fed by a bounded queue. A full queue refuses a
// job at once (the service answers BUSY) instead of stalling request intake.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace grasp::service {

class WorkerPool {
 public:
  struct Job {
    std::function<void()> run;     ///< on a worker thread
    std::function<void()> reject;  ///< instead of run, when the pool shuts down first
  };

  /// @throws std::invalid_argument when threads < 1 or queue_capacity < 1.
  WorkerPool(int threads, int queue_capacity);
  /// Calls Shutdown() if it was not called.
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Queues `job`. @returns false at once when the queue is full or shut down.
  bool TrySubmit(Job job);

  /// Stops accepting jobs, calls `reject` of every queued job not yet started (on
  /// the calling thread), lets running jobs finish and joins the workers.
  void Shutdown();

  int threads() const { return static_cast<int>(workers_.size()); }
  int capacity() const { return capacity_; }
  int queue_depth() const;
  int in_flight() const;

 private:
  void Work();

  const int capacity_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<Job> queue_;
  int running_{0};
  bool stopping_{false};
  std::vector<std::thread> workers_;
};

}  // namespace grasp::service
