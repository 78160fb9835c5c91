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

bool WorkerPool::TrySubmit(Job job) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ || static_cast<int>(queue_.size()) >= capacity_) return false;
    queue_.push_back(std::move(job));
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
    rejected.swap(queue_);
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
  return static_cast<int>(queue_.size());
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
      ready_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;  // Shutdown() rejects what is left
      job = std::move(queue_.front());
      queue_.pop_front();
      ++running_;
    }
    job.run();  // jobs catch their own exceptions (the service boundary)
    std::lock_guard<std::mutex> lock(mutex_);
    --running_;
  }
}

}  // namespace grasp::service
