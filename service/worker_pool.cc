#include "worker_pool.h"

#include <algorithm>
#include <exception>
#include <functional>
#include <numeric>
#include <stdexcept>
#include <string>

#include "log_line.h"

namespace grasp::service {
namespace {

// Runs fn; an exception it lets out is reported, not propagated.
void RunGuarded(const std::function<void()>& fn, const char* what) {
  try {
    fn();
  } catch (const std::exception& e) {
    WriteLogLine(std::string("internal error: ") + what + " failed: " + e.what());
  } catch (...) {
    WriteLogLine(std::string("internal error: ") + what + " failed");
  }
}

}  // namespace

WorkerPool::WorkerPool(int threads, int queue_capacity, std::array<int, 2> lane_workers)
    : capacity_(queue_capacity), lane_limit_(lane_workers) {
  static_assert(kLanes == 2, "the constructor takes one limit per lane");
  if (threads < 1) throw std::invalid_argument("worker threads " + std::to_string(threads) + " must be >= 1");
  if (queue_capacity < 1) {
    throw std::invalid_argument("queue capacity " + std::to_string(queue_capacity) + " must be >= 1");
  }
  for (int lane = 0; lane < kLanes; ++lane) {
    if (lane_limit_[lane] < 0) {
      throw std::invalid_argument("worker pool lane " + std::to_string(lane) + " limit " +
                                  std::to_string(lane_limit_[lane]) + " must be >= 0");
    }
  }
  workers_.reserve(static_cast<std::size_t>(threads));
  for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { Work(); });
  timer_ = std::thread([this] { Expire(); });
}

WorkerPool::~WorkerPool() { Shutdown(); }

namespace {
void CheckLane(int lane) {
  if (lane < 0 || lane >= WorkerPool::kLanes) {
    throw std::invalid_argument("worker pool lane " + std::to_string(lane) + " is not in 0.." +
                                std::to_string(WorkerPool::kLanes - 1));
  }
}
}  // namespace

bool WorkerPool::LaneFull(int lane) const {
  CheckLane(lane);
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(queues_[lane].size()) >= capacity_;
}

bool WorkerPool::TrySubmit(Job job, int lane) {
  CheckLane(lane);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    std::deque<Job>& queue = queues_[lane];
    if (stopping_ || static_cast<int>(queue.size()) >= capacity_) return false;
    const bool timed = job.expire != nullptr && job.deadline != Clock::time_point::max();
    queue.push_back(std::move(job));
    if (timed) deadline_changed_.notify_one();
  }
  ready_.notify_one();
  return true;
}

void WorkerPool::Expire() {
  std::vector<Job> due;
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    Clock::time_point next = Clock::time_point::max();
    const Clock::time_point now = Clock::now();
    for (std::deque<Job>& queue : queues_) {
      for (auto it = queue.begin(); it != queue.end();) {
        if (it->expire == nullptr) {
          ++it;
        } else if (it->deadline <= now) {
          due.push_back(std::move(*it));
          it = queue.erase(it);
        } else {
          next = std::min(next, it->deadline);
          ++it;
        }
      }
    }
    if (!due.empty()) {
      lock.unlock();
      for (Job& job : due) {
        RunGuarded(job.expire, "an expired job's reply");  // outside the lock; the timer goes on
      }
      due.clear();
      lock.lock();
      continue;
    }
    if (next == Clock::time_point::max()) {
      deadline_changed_.wait(lock);
    } else {
      deadline_changed_.wait_until(lock, next);
    }
  }
}

void WorkerPool::Shutdown() {
  std::deque<Job> rejected;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ && workers_.empty()) return;
    stopping_ = true;
    for (std::deque<Job>& queue : queues_) {
      for (Job& job : queue) rejected.push_back(std::move(job));
      queue.clear();
    }
  }
  ready_.notify_all();
  deadline_changed_.notify_all();
  if (timer_.joinable()) timer_.join();
  for (Job& job : rejected) {
    if (job.reject) RunGuarded(job.reject, "a rejected job's reply");
  }
  for (std::thread& worker : workers_) worker.join();
  std::lock_guard<std::mutex> lock(mutex_);
  workers_.clear();
}

int WorkerPool::queue_depth() const {
  const std::array<int, kLanes> depths = lane_depths();
  return std::accumulate(depths.begin(), depths.end(), 0);
}

std::array<int, WorkerPool::kLanes> WorkerPool::lane_depths() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::array<int, kLanes> depths{};
  for (std::size_t lane = 0; lane < depths.size(); ++lane) depths[lane] = static_cast<int>(queues_[lane].size());
  return depths;
}

int WorkerPool::in_flight() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return running_;
}

int WorkerPool::lane_workers(int lane) const {
  if (lane < 0 || lane >= kLanes) throw std::invalid_argument("worker pool lane " + std::to_string(lane) + " is not in 0..1");
  return lane_limit_[lane] > 0 ? std::min(lane_limit_[lane], threads()) : threads();
}

int WorkerPool::NextLane() const {
  for (int k = 0; k < kLanes; ++k) {
    const int lane = (next_lane_ + k) % kLanes;
    const bool room = lane_limit_[lane] == 0 || lane_running_[lane] < lane_limit_[lane];
    if (!queues_[lane].empty() && room) return lane;
  }
  return -1;
}

void WorkerPool::Work() {
  for (;;) {
    Job job;
    int lane = -1;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      ready_.wait(lock, [&] { return stopping_ || NextLane() >= 0; });
      if (stopping_) return;  // Shutdown() rejects what is left
      lane = NextLane();
      next_lane_ = (lane + 1) % kLanes;  // the other lanes go first next time
      job = std::move(queues_[lane].front());
      queues_[lane].pop_front();
      ++running_;
      ++lane_running_[lane];
    }
    // Jobs catch their own exceptions (the service boundary); one that still
    // escapes (its reply failed) must not take the worker, and the service, down.
    RunGuarded(job.run, "a job");
    bool was_full = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      --running_;
      was_full = lane_limit_[lane] > 0 && lane_running_[lane] == lane_limit_[lane];
      --lane_running_[lane];
    }
    // A job of this lane may be waiting for the room just made, while the
    // workers idle in wait() were not woken when it was queued.
    if (was_full) ready_.notify_all();
  }
}

}  // namespace grasp::service
