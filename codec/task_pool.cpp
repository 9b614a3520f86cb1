#include "codec/task_pool.h"

#include <pthread.h>
#include <signal.h>

namespace camrig {

struct TaskPool::Batch {
  const std::function<void(std::size_t)>* task;
  std::size_t remaining;
};

TaskPool::TaskPool(int workers) {
  // Workers start with every signal blocked (threads inherit the creator's mask): a daemon that
  // takes SIGTERM through a signalfd must not have it delivered to, and kill the process from, a
  // worker created before the daemon blocked its signals.
  sigset_t all, previous;
  sigfillset(&all);
  pthread_sigmask(SIG_SETMASK, &all, &previous);
  for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { WorkerLoop(); });
  pthread_sigmask(SIG_SETMASK, &previous, nullptr);
}

TaskPool::~TaskPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  work_ready_.notify_all();
  for (std::thread& t : threads_) t.join();
}

void TaskPool::RunItem(const Item& item) {
  (*item.batch->task)(item.index);
  bool last = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    last = --item.batch->remaining == 0;
  }
  if (last) batch_done_.notify_all();
}

void TaskPool::WorkerLoop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    work_ready_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
    if (queue_.empty()) return;  // stopping, nothing left
    const Item item = queue_.front();
    queue_.pop_front();
    lock.unlock();
    RunItem(item);
    lock.lock();
  }
}

void TaskPool::RunBatch(std::size_t count, const std::function<void(std::size_t)>& task) {
  if (count == 0) return;
  Batch batch{&task, count};
  std::unique_lock<std::mutex> lock(mutex_);
  for (std::size_t i = 0; i < count; ++i) queue_.push_back({&batch, i});
  lock.unlock();
  work_ready_.notify_all();
  lock.lock();
  // Help until this batch is done: take queued items (ours or another caller's), else wait.
  while (batch.remaining > 0) {
    if (!queue_.empty()) {
      const Item item = queue_.front();
      queue_.pop_front();
      lock.unlock();
      RunItem(item);
      lock.lock();
    } else {
      batch_done_.wait(lock, [&] { return batch.remaining == 0 || !queue_.empty(); });
    }
  }
}

}  // namespace camrig
