#pragma once
// A fixed pool of worker threads fed by bounded queues, one per lane (the service
// queues plans and object requests in separate lanes). A full lane refuses a job
// at once (the service answers BUSY) instead of stalling request intake; lanes
// are served in turn, so a flood in one lane neither starves nor fills another.
// A lane may be limited to fewer workers than the pool has, so that slow jobs of
// that lane (mesh loads) never hold every worker. A job queued with a deadline
// that is still queued then is expired (the service answers DEADLINE_EXCEEDED at
// the deadline, not once a worker is free).

#include <array>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace grasp::service {

class WorkerPool {
 public:
  using Clock = std::chrono::steady_clock;
  struct Job {
    Job() = default;
    Job(std::function<void()> run_job, std::function<void()> reject_job, std::function<void()> expire_job = nullptr,
        Clock::time_point expire_at = Clock::time_point::max())
        : run(std::move(run_job)), reject(std::move(reject_job)), expire(std::move(expire_job)), deadline(expire_at) {}
    std::function<void()> run;     ///< on a worker thread
    std::function<void()> reject;  ///< instead of run, when the pool shuts down first
    /// Instead of run, when still queued at `deadline` (on the pool's timer
    /// thread, at the deadline); none when empty.
    std::function<void()> expire;
    Clock::time_point deadline{Clock::time_point::max()};
  };

  static constexpr int kLanes = 2;

  /// `queue_capacity` is per lane. `lane_workers[lane]` is the most workers
  /// that run that lane's jobs at once; 0: any number.
  /// @throws std::invalid_argument when threads < 1, queue_capacity < 1 or a
  ///         lane limit is negative.
  WorkerPool(int threads, int queue_capacity, std::array<int, 2> lane_workers = {0, 0});
  /// Calls Shutdown() if it was not called.
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Queues `job` in `lane` (0..kLanes-1). @returns false at once when that
  /// lane is full or the pool is shut down.
  bool TrySubmit(Job job, int lane = 0);
  /// Whether TrySubmit to `lane` would now return false for a full lane (a
  /// caller's cheap refusal before costly checks; TrySubmit decides again).
  bool LaneFull(int lane) const;

  /// Stops accepting jobs, calls `reject` of every queued job not yet started (on
  /// the calling thread), lets running jobs finish and joins the workers and the
  /// timer.
  void Shutdown();

  int threads() const { return static_cast<int>(workers_.size()); }
  int capacity() const { return capacity_; }  ///< per lane
  int queue_depth() const;                     ///< all lanes
  /// Jobs waiting in each lane, read together. @throws nothing.
  std::array<int, kLanes> lane_depths() const;
  int in_flight() const;
  /// The most workers `lane` may use at once (threads() when not limited).
  int lane_workers(int lane) const;

 private:
  void Work();
  // The timer thread: expires queued jobs whose deadline has come.
  void Expire();
  // The lane whose job a free worker takes next, or -1; under mutex_.
  int NextLane() const;

  const int capacity_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<Job> queues_[kLanes];
  int next_lane_{0};  // the lane served first when several have jobs
  int running_{0};
  std::array<int, kLanes> lane_limit_{};    // of workers per lane; 0: none
  std::array<int, kLanes> lane_running_{};  // jobs of each lane running
  bool stopping_{false};
  std::vector<std::thread> workers_;
  std::condition_variable deadline_changed_;  // a job with a deadline was queued, or stopping
  std::thread timer_;
};

}  // namespace grasp::service
