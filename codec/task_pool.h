// A small pool of worker threads for splitting one frame's encoding into bands. The thread that
// submits a batch works on it too (and on other batches' tasks while it waits), so several writer
// threads can share one pool without deadlock and a busy pool never idles the caller.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace camrig {

class TaskPool {
 public:
  // workers = 0: every batch runs on the calling thread alone.
  explicit TaskPool(int workers);
  ~TaskPool();
  TaskPool(const TaskPool&) = delete;
  TaskPool& operator=(const TaskPool&) = delete;

  int workers() const { return static_cast<int>(threads_.size()); }

  // Runs task(0) .. task(count - 1), on the pool and on the calling thread; returns when all are done.
  void RunBatch(std::size_t count, const std::function<void(std::size_t)>& task);

 private:
  struct Batch;
  struct Item {
    Batch* batch;
    std::size_t index;
  };

  void WorkerLoop();
  void RunItem(const Item& item);  // with mutex_ unlocked

  std::mutex mutex_;
  std::condition_variable work_ready_;
  std::condition_variable batch_done_;
  std::deque<Item> queue_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace camrig
