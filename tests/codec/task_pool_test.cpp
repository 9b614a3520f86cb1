#include "codec/task_pool.h"

#include <gtest/gtest.h>
#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <set>
#include <thread>

namespace camrig {
namespace {

TEST(TaskPool, RunsEveryTaskOnceAndReturnsWhenDone) {
  for (const int workers : {0, 1, 3}) {
    TaskPool pool(workers);
    std::vector<std::atomic<int>> runs(37);
    pool.RunBatch(runs.size(), [&](std::size_t i) { ++runs[i]; });
    for (std::size_t i = 0; i < runs.size(); ++i)
      EXPECT_EQ(runs[i].load(), 1) << workers << " workers, task " << i;
  }
}

TEST(TaskPool, UsesItsWorkersAndTheCaller) {
  TaskPool pool(2);
  std::mutex m;
  std::set<std::thread::id> ids;
  std::atomic<int> waiting{0};
  // Each task waits until three are running at once, so all three threads must take one.
  pool.RunBatch(3, [&](std::size_t) {
    {
      std::lock_guard<std::mutex> lock(m);
      ids.insert(std::this_thread::get_id());
    }
    ++waiting;
    while (waiting.load() < 3) std::this_thread::yield();
  });
  EXPECT_EQ(ids.size(), 3u);
  EXPECT_TRUE(ids.count(std::this_thread::get_id()));
}

TEST(TaskPool, ConcurrentCallersShareThePool) {
  TaskPool pool(1);
  std::atomic<int> total{0};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&] {
      for (int r = 0; r < 50; ++r) pool.RunBatch(5, [&](std::size_t) { ++total; });
    });
  }
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(total.load(), 4 * 50 * 5);
}

TEST(TaskPool, WorkersBlockEverySignalSoTheDaemonsSignalfdGetsThem) {
  TaskPool pool(2);
  std::atomic<int> blocked{0};
  // Tasks run on the workers (the caller blocks nothing here): count those with SIGTERM blocked.
  sigset_t mine;
  pthread_sigmask(SIG_SETMASK, nullptr, &mine);
  ASSERT_FALSE(sigismember(&mine, SIGTERM));
  std::atomic<int> started{0};
  pool.RunBatch(3, [&](std::size_t) {
    ++started;
    while (started.load() < 3) std::this_thread::yield();  // one task per thread
    sigset_t set;
    pthread_sigmask(SIG_SETMASK, nullptr, &set);
    if (sigismember(&set, SIGTERM) && sigismember(&set, SIGINT)) ++blocked;
  });
  EXPECT_EQ(blocked.load(), 2);  // both workers, not the caller
}

}  // namespace
}  // namespace camrig
