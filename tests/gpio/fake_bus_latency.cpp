// Measures the fake bus: how long Drive() takes with N subscribers, and how long after the master's
// timestamp each subscriber process has the edge in hand (poll wake-up + ReadEvents).
//
//   gpio_fake_bus_latency [subscribers=12] [edges=500] [interval_us=2000] [fifo]
//
// `fifo` runs the master under SCHED_FIFO (as `camrig trigger --realtime` does), so that waking the
// subscribers does not preempt it in the middle of the fan-out.
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "gpio/fake_bus.h"
#include "gpio/gpio.h"

namespace camrig {
namespace {

void PrintStats(const char* what, std::vector<Nanos> v) {
  if (v.empty()) {
    std::printf("%-28s no samples\n", what);
    return;
  }
  std::sort(v.begin(), v.end());
  auto at = [&](double q) {
    return static_cast<double>(v[static_cast<std::size_t>(q * (v.size() - 1))]) / 1e3;
  };
  std::printf("%-28s n=%zu  p50=%.1f us  p90=%.1f us  p99=%.1f us  max=%.1f us\n", what, v.size(), at(0.5),
              at(0.9), at(0.99), static_cast<double>(v.back()) / 1e3);
}

int Run(int subscribers, int edges, int interval_us, bool fifo) {
  const std::string bus = "/tmp/crg-lat-" + std::to_string(::getpid());
  if (const Status s = CreateFakeBus(bus); !s.ok()) {
    std::fprintf(stderr, "%s\n", s.error().message().c_str());
    return 1;
  }
  LineConfig config;
  config.bus_path = bus;
  config.edge = EdgeSelect::kBoth;

  std::vector<std::pair<pid_t, int>> children;
  for (int i = 0; i < subscribers; ++i) {
    int fds[2];
    if (::pipe(fds) != 0) return 1;
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(fds[0]);
      auto source = OpenEdgeSource(config);
      if (!source.ok()) _exit(2);
      std::vector<Nanos> latencies;
      std::vector<EdgeEvent> events;
      while (static_cast<int>(latencies.size()) < edges) {
        pollfd pfd{(*source)->fd(), POLLIN, 0};
        if (::poll(&pfd, 1, 5000) <= 0) break;
        events.clear();
        if (!(*source)->ReadEvents(&events).ok()) break;
        const Nanos now = MonotonicNow();
        for (const auto& e : events) latencies.push_back(now - e.timestamp);
      }
      const auto bytes = static_cast<ssize_t>(latencies.size() * sizeof(Nanos));
      if (::write(fds[1], latencies.data(), static_cast<std::size_t>(bytes)) != bytes) _exit(3);
      source->reset();
      _exit(0);
    }
    ::close(fds[1]);
    children.emplace_back(pid, fds[0]);
  }
  for (;;) {
    const auto n = CountFakeBusSubscribers(bus, config.line);
    if (n.ok() && *n == static_cast<std::size_t>(subscribers)) break;
    ::usleep(1000);
  }

  bool got_fifo = false;
  if (fifo) {
    sched_param param{};
    param.sched_priority = 50;
    got_fifo = ::sched_setscheduler(0, SCHED_FIFO, &param) == 0;
  }
  auto master = OpenOutputLine(config);
  if (!master.ok()) {
    std::fprintf(stderr, "%s\n", master.error().message().c_str());
    return 1;
  }
  std::vector<Nanos> drive_cost;
  Nanos next = MonotonicNow() + 10 * kNanosPerMilli;
  for (int i = 0; i < edges; ++i) {
    SleepUntil(next);
    next += interval_us * kNanosPerMicro;
    const Nanos before = MonotonicNow();
    const auto t = (*master)->Drive(i % 2 == 0);
    if (!t.ok()) return 1;
    drive_cost.push_back(MonotonicNow() - before);
  }

  std::vector<Nanos> receive;
  std::size_t short_children = 0;
  for (const auto& [pid, fd] : children) {
    std::vector<Nanos> mine(static_cast<std::size_t>(edges));
    ssize_t got = 0;
    auto* p = reinterpret_cast<char*>(mine.data());  // NOLINT: raw bytes from the pipe
    for (ssize_t n;
         (n = ::read(fd, p + got, mine.size() * sizeof(Nanos) - static_cast<std::size_t>(got))) > 0;) {
      got += n;
    }
    mine.resize(static_cast<std::size_t>(got) / sizeof(Nanos));
    if (static_cast<int>(mine.size()) < edges) ++short_children;
    receive.insert(receive.end(), mine.begin(), mine.end());
    ::close(fd);
    ::waitpid(pid, nullptr, 0);
  }
  master->reset();
  (void)RemoveFakeBus(bus);

  std::printf("fake bus: %d subscriber processes, %d edges every %d us, %ld CPUs, master %s\n", subscribers,
              edges, interval_us, ::sysconf(_SC_NPROCESSORS_ONLN),
              got_fifo ? "SCHED_FIFO" : (fifo ? "SCHED_OTHER (SCHED_FIFO refused)" : "SCHED_OTHER"));
  PrintStats("Drive() (stamp + fan-out)", drive_cost);
  PrintStats("stamp -> subscriber has it", receive);
  std::printf("subscribers that missed edges: %zu\n", short_children);
  return 0;
}

}  // namespace
}  // namespace camrig

int main(int argc, char** argv) {
  const int subscribers = argc > 1 ? std::atoi(argv[1]) : 12;
  const int edges = argc > 2 ? std::atoi(argv[2]) : 500;
  const int interval_us = argc > 3 ? std::atoi(argv[3]) : 2000;
  const bool fifo = argc > 4 && std::string(argv[4]) == "fifo";
  if (subscribers < 1 || edges < 1 || interval_us < 1 || (argc > 4 && !fifo) || argc > 5) {
    std::fprintf(stderr, "usage: %s [subscribers>=1] [edges>=1] [interval_us>=1] [fifo]\n", argv[0]);
    return 2;
  }
  return camrig::Run(subscribers, edges, interval_us, fifo);
}
