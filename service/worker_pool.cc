#include "worker_pool.h"

#include <stdexcept>
#include <string>

namespace grasp::service {

WorkerPool::WorkerPool(int threads, int queue_capacity) : capacity_(queue_capacity) {
  if (threads < 1) throw std::invalid_argument("worker threads " + std::to_string(threads) + " must be >= 1");
  if (queue_capacity < 1) {
    throw std::invalid_argument("queue capacity " + std::to_string(queue_capacity) + " must be >= 1");
  }
  workers_.reserve(static_cast<std::size_t>(threads));
  for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { Work(); });
}

WorkerPool::~WorkerPool() { Shutdown(); }

bool WorkerPool::TrySubmit(Job job, int lane) {
  if (lane < 0 || lane >= kLanes) throw std::invalid_argument("worker pool lane " + std::to_string(lane) + " is not in 0..1");
  {
    std::lock_guard<std::mutex> lock(mutex_);
    std::deque<Job>& queue = queues_[lane];
    if (stopping_ || static_cast<int>(queue.size()) >= capacity_) return false;
    queue.push_back(std::move(job));
  }
  ready_.notify_one();
  return true;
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
  for (Job& job : rejected) {
    if (job.reject) job.reject();
  }
  for (std::thread& worker : workers_) worker.join();
  std::lock_guard<std::mutex> lock(mutex_);
  workers_.clear();
}

int WorkerPool::queue_depth() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::size_t depth = 0;
  for (const std::deque<Job>& queue : queues_) depth += queue.size();
  return static_cast<int>(depth);
}

int WorkerPool::in_flight() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return running_;
}

void WorkerPool::Work() {
  for (;;) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      const auto pending = [this] {
        for (const std::deque<Job>& queue : queues_) {
          if (!queue.empty()) return true;
        }
        return false;
      };
      ready_.wait(lock, [&] { return stopping_ || pending(); });
      if (stopping_) return;  // Shutdown() rejects what is left
      int lane = next_lane_;
      while (queues_[lane].empty()) lane = (lane + 1) % kLanes;  // one is not empty
      next_lane_ = (lane + 1) % kLanes;  // the other lanes go first next time
      job = std::move(queues_[lane].front());
      queues_[lane].pop_front();
      ++running_;
    }
    job.run();  // jobs catch their own exceptions (the service boundary)
    std::lock_guard<std::mutex> lock(mutex_);
    --running_;
  }
}

}  // namespace grasp::service
