// The fake junction-box bus, across real processes: the test process is the master, forked children
// are the nodes. Children report what they received through a pipe; the truth is what the master drove.
#include "gpio/fake_bus.h"

#include <dirent.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "common/unique_fd.h"
#include "gpio/gpio.h"

namespace camrig {
namespace {

std::atomic<int> g_bus_counter{0};

// A bus of its own per test (tests run in parallel): short, because socket paths are limited to 107 bytes.
class FakeBusTest : public ::testing::Test {
 protected:
  void SetUp() override {
    bus_ = "/tmp/crg-" + std::to_string(::getpid()) + "-" + std::to_string(g_bus_counter++);
    ASSERT_TRUE(CreateFakeBus(bus_).ok());
  }
  void TearDown() override {
    for (const auto& child : children_) {
      ::kill(child.pid, SIGKILL);
      ::waitpid(child.pid, nullptr, 0);
    }
    EXPECT_TRUE(RemoveFakeBus(bus_).ok());
    EXPECT_FALSE(std::filesystem::exists(bus_));
  }

  LineConfig Config(EdgeSelect edge = EdgeSelect::kBoth, bool active_low = false) const {
    LineConfig config;
    config.backend = "fake";
    config.bus_path = bus_;
    config.line = "trigger";
    config.edge = edge;
    config.active_low = active_low;
    return config;
  }

  struct Child {
    pid_t pid = -1;
    UniqueFd from_child;  // the child's report
    UniqueFd to_child;    // "go" signals
  };

  // Forks a node that opens an edge source with `config`, then runs `body(source, to_parent, from_parent)`
  // and exits. The child never returns into GoogleTest.
  Child& Spawn(const LineConfig& config,
               std::function<void(EdgeSource&, int to_parent, int from_parent)> body) {
    int up[2];
    int down[2];
    EXPECT_EQ(::pipe(up), 0);
    EXPECT_EQ(::pipe(down), 0);
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(up[0]);
      ::close(down[1]);
      auto source = OpenEdgeSource(config);
      if (!source.ok()) _exit(3);
      body(**source, up[1], down[0]);
      source->reset();  // removes the socket
      _exit(0);
    }
    ::close(up[1]);
    ::close(down[0]);
    Child child;
    child.pid = pid;
    child.from_child.reset(up[0]);
    child.to_child.reset(down[1]);
    children_.push_back(std::move(child));
    return children_.back();
  }

  // Waits until `n` subscribers are bound on the line (the nodes are up).
  void WaitForSubscribers(std::size_t n) {
    const Nanos deadline = MonotonicNow() + 20 * kNanosPerSecond;
    for (;;) {
      const auto count = CountFakeBusSubscribers(bus_, "trigger");
      ASSERT_TRUE(count.ok()) << count.error().message();
      if (*count == n) return;
      ASSERT_LT(MonotonicNow(), deadline) << "only " << *count << " of " << n << " subscribers came up";
      ::usleep(2000);
    }
  }

  static std::vector<std::string> SocketFiles(const std::string& dir) {
    std::vector<std::string> names;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
      if (entry.path().extension() == ".sock") names.push_back(entry.path().filename());
    }
    return names;
  }

  std::string bus_;
  std::vector<Child> children_;
};

// Child side (never returns into GoogleTest on failure: exits with a code the parent sees).
void WriteReport(int to_parent, const std::vector<EdgeEvent>& events) {
  const std::uint32_t n = static_cast<std::uint32_t>(events.size());
  if (::write(to_parent, &n, sizeof(n)) != sizeof(n)) _exit(4);
  for (const auto& e : events) {
    if (::write(to_parent, &e, sizeof(e)) != sizeof(e)) _exit(4);
  }
}

// Polls until `count` events arrived (or 20 s passed), then writes them to the parent.
void ReceiveAndReport(EdgeSource& source, int to_parent, std::size_t count) {
  std::vector<EdgeEvent> events;
  const Nanos deadline = MonotonicNow() + 20 * kNanosPerSecond;
  while (events.size() < count && MonotonicNow() < deadline) {
    pollfd pfd{source.fd(), POLLIN, 0};
    if (::poll(&pfd, 1, 100) > 0 && !source.ReadEvents(&events).ok()) break;
  }
  WriteReport(to_parent, events);
}

void WaitForByte(int fd) {
  char c;
  if (::read(fd, &c, 1) != 1) _exit(5);
}

void SendByteOrExit(int fd) {
  const char c = 'g';
  if (::write(fd, &c, 1) != 1) _exit(5);
}

void SendByte(int fd) {
  const char c = 'g';
  ASSERT_EQ(::write(fd, &c, 1), 1);
}

bool ReadAll(int fd, void* buf, std::size_t size) {
  auto* p = static_cast<char*>(buf);
  while (size > 0) {
    const ssize_t n = ::read(fd, p, size);
    if (n <= 0) return false;
    p += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

std::vector<EdgeEvent> CollectReport(int fd) {
  std::uint32_t n = 0;
  if (!ReadAll(fd, &n, sizeof(n))) {
    ADD_FAILURE() << "the child sent no report";
    return {};
  }
  std::vector<EdgeEvent> events(n);
  if (n > 0 && !ReadAll(fd, events.data(), n * sizeof(EdgeEvent))) ADD_FAILURE() << "short report";
  return events;
}

int ExitCode(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

struct Driven {
  Edge edge;
  Nanos timestamp;
};

// Drives `pulses` high/low pulses and returns what was driven, in order.
std::vector<Driven> DrivePulses(OutputLine& line, int pulses) {
  std::vector<Driven> driven;
  for (int i = 0; i < pulses; ++i) {
    auto up = line.Drive(true);
    EXPECT_TRUE(up.ok());
    driven.push_back({Edge::kRising, *up});
    auto down = line.Drive(false);
    EXPECT_TRUE(down.ok());
    driven.push_back({Edge::kFalling, *down});
  }
  return driven;
}

TEST_F(FakeBusTest, EverySubscriberProcessGetsTheMastersTimestampAndSequence) {
  constexpr int kNodes = 4;
  constexpr int kPulses = 5;
  for (int i = 0; i < kNodes; ++i) {
    Spawn(Config(EdgeSelect::kBoth),
          [](EdgeSource& s, int up, int) { ReceiveAndReport(s, up, 2 * kPulses); });
  }
  WaitForSubscribers(kNodes);
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok()) << master.error().message();
  const std::vector<Driven> driven = DrivePulses(**master, kPulses);

  for (auto& child : children_) {
    const std::vector<EdgeEvent> got = CollectReport(child.from_child.get());
    ASSERT_EQ(got.size(), driven.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].timestamp, driven[i].timestamp) << "edge " << i;
      EXPECT_EQ(got[i].edge, driven[i].edge) << "edge " << i;
      EXPECT_EQ(got[i].sequence, i + 1) << "edge " << i;
    }
    EXPECT_EQ(ExitCode(child.pid), 0);
  }
  children_.clear();
}

TEST_F(FakeBusTest, EdgeSelectionFiltersAndNumbersLikeTheKernel) {
  constexpr int kPulses = 3;
  Spawn(Config(EdgeSelect::kRising), [](EdgeSource& s, int up, int) { ReceiveAndReport(s, up, kPulses); });
  Spawn(Config(EdgeSelect::kFalling), [](EdgeSource& s, int up, int) { ReceiveAndReport(s, up, kPulses); });
  Spawn(Config(EdgeSelect::kBoth), [](EdgeSource& s, int up, int) { ReceiveAndReport(s, up, 2 * kPulses); });
  WaitForSubscribers(3);
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok()) << master.error().message();
  const std::vector<Driven> driven = DrivePulses(**master, kPulses);

  const std::vector<EdgeEvent> rising = CollectReport(children_[0].from_child.get());
  const std::vector<EdgeEvent> falling = CollectReport(children_[1].from_child.get());
  const std::vector<EdgeEvent> both = CollectReport(children_[2].from_child.get());
  ASSERT_EQ(rising.size(), static_cast<std::size_t>(kPulses));
  ASSERT_EQ(falling.size(), static_cast<std::size_t>(kPulses));
  ASSERT_EQ(both.size(), 2u * kPulses);
  for (int i = 0; i < kPulses; ++i) {
    const auto k = static_cast<std::size_t>(i);
    EXPECT_EQ(rising[k].edge, Edge::kRising);
    EXPECT_EQ(rising[k].timestamp, driven[2 * k].timestamp);
    EXPECT_EQ(rising[k].sequence, k + 1);  // no gaps: only reported edges are numbered
    EXPECT_EQ(falling[k].edge, Edge::kFalling);
    EXPECT_EQ(falling[k].timestamp, driven[2 * k + 1].timestamp);
    EXPECT_EQ(falling[k].sequence, k + 1);
  }
  for (std::size_t i = 0; i < both.size(); ++i) EXPECT_EQ(both[i].sequence, i + 1);
}

TEST_F(FakeBusTest, ActiveLowInvertsEdgesAndLevel) {
  constexpr int kPulses = 2;
  // An active-low input sees the master's falling (physical) edges as its rising ones.
  Spawn(Config(EdgeSelect::kRising, /*active_low=*/true),
        [](EdgeSource& s, int up, int) { ReceiveAndReport(s, up, kPulses); });
  WaitForSubscribers(1);
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok()) << master.error().message();
  auto level_normal = OpenEdgeSource(Config(EdgeSelect::kBoth, false));
  auto level_inverted = OpenEdgeSource(Config(EdgeSelect::kBoth, true));
  ASSERT_TRUE(level_normal.ok() && level_inverted.ok());
  EXPECT_FALSE(*(*level_normal)->Level());
  EXPECT_TRUE(*(*level_inverted)->Level());

  const std::vector<Driven> driven = DrivePulses(**master, kPulses);
  const std::vector<EdgeEvent> got = CollectReport(children_[0].from_child.get());
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kPulses));
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].edge, Edge::kRising);
    EXPECT_EQ(got[k].timestamp, driven[2 * k + 1].timestamp) << "should follow the physical falling edge";
    EXPECT_EQ(got[k].sequence, k + 1);
  }

  ASSERT_TRUE((*master)->Drive(true).ok());
  EXPECT_TRUE(*(*level_normal)->Level());
  EXPECT_FALSE(*(*level_inverted)->Level());
}

TEST_F(FakeBusTest, ActiveLowOutputDrivesThePinLow) {
  auto master = OpenOutputLine(Config(EdgeSelect::kBoth, /*active_low=*/true));
  ASSERT_TRUE(master.ok()) << master.error().message();
  auto input = OpenEdgeSource(Config(EdgeSelect::kBoth));
  ASSERT_TRUE(input.ok());
  EXPECT_TRUE(*(*input)->Level()) << "an inactive active-low output holds the pin high";
  const auto t = (*master)->Drive(true);
  ASSERT_TRUE(t.ok());
  EXPECT_FALSE(*(*input)->Level());
  std::vector<EdgeEvent> events;
  ASSERT_TRUE((*input)->ReadEvents(&events).ok());
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].edge, Edge::kFalling);
  EXPECT_EQ(events[0].timestamp, *t);
}

TEST_F(FakeBusTest, DrivingTheSameLevelIsNoEdge) {
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok());
  auto input = OpenEdgeSource(Config(EdgeSelect::kBoth));
  ASSERT_TRUE(input.ok());
  ASSERT_TRUE((*master)->Drive(true).ok());
  ASSERT_TRUE((*master)->Drive(true).ok());
  ASSERT_TRUE((*master)->Drive(false).ok());
  std::vector<EdgeEvent> events;
  ASSERT_TRUE((*input)->ReadEvents(&events).ok());
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[1].sequence, 2u);
}

TEST_F(FakeBusTest, ASubscriberThatStopsReadingOverflowsAndSeesTheGap) {
  constexpr int kFlood = 40;  // far more than a datagram queue holds (net.unix.max_dgram_qlen)
  constexpr int kStep = 4;    // the reading node acknowledges every kStep edges
  Spawn(Config(EdgeSelect::kBoth), [](EdgeSource& s, int up, int down) {
    WaitForByte(down);  // not reading while the master floods the line
    std::vector<EdgeEvent> queued;
    if (!s.ReadEvents(&queued).ok()) _exit(6);
    SendByteOrExit(up);  // drained: the master may send the last edge
    ReceiveAndReport(s, up, 1);
    WriteReport(up, queued);
  });
  // A node on the same line that keeps reading sees every edge: the stalled one does not hold it up.
  Spawn(Config(EdgeSelect::kBoth), [](EdgeSource& s, int up, int) {
    std::vector<EdgeEvent> events;
    std::size_t acked = 0;
    const Nanos deadline = MonotonicNow() + 20 * kNanosPerSecond;
    while (events.size() < static_cast<std::size_t>(kFlood + 1) && MonotonicNow() < deadline) {
      pollfd pfd{s.fd(), POLLIN, 0};
      if (::poll(&pfd, 1, 100) > 0 && !s.ReadEvents(&events).ok()) break;
      for (; acked + std::size_t{kStep} <= events.size(); acked += kStep) SendByteOrExit(up);
    }
    WriteReport(up, events);
  });
  WaitForSubscribers(2);
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok());
  Child& stalled = children_[0];
  Child& reader = children_[1];
  std::vector<Nanos> driven;
  for (int i = 0; i < kFlood; ++i) {
    const auto t = (*master)->Drive(i % 2 == 0);
    ASSERT_TRUE(t.ok());
    driven.push_back(*t);
    if (i % kStep == kStep - 1) {
      char ack;
      ASSERT_EQ(::read(reader.from_child.get(), &ack, 1), 1) << "the reading node fell silent";
    }
  }
  SendByte(stalled.to_child.get());
  char ack;
  ASSERT_EQ(::read(stalled.from_child.get(), &ack, 1), 1);
  const auto t_last = (*master)->Drive(kFlood % 2 == 0);
  ASSERT_TRUE(t_last.ok());

  const std::vector<EdgeEvent> last = CollectReport(stalled.from_child.get());
  const std::vector<EdgeEvent> queued = CollectReport(stalled.from_child.get());
  ASSERT_EQ(last.size(), 1u);
  EXPECT_EQ(last[0].sequence, static_cast<std::uint64_t>(kFlood + 1));
  EXPECT_EQ(last[0].timestamp, *t_last);
  ASSERT_FALSE(queued.empty());
  ASSERT_LT(queued.size(), static_cast<std::size_t>(kFlood)) << "the queue should have overflowed";
  // What was queued is the start of the flood, in order, with the master's timestamps.
  for (std::size_t i = 0; i < queued.size(); ++i) {
    EXPECT_EQ(queued[i].sequence, i + 1);
    EXPECT_EQ(queued[i].timestamp, driven[i]);
  }
  LockoutFilter filter(0);
  for (const auto& e : queued) filter.Accept(e);
  filter.Accept(last[0]);
  EXPECT_EQ(filter.missed(), static_cast<std::uint64_t>(kFlood + 1) - queued.size() - 1);

  const std::vector<EdgeEvent> all = CollectReport(reader.from_child.get());
  ASSERT_EQ(all.size(), static_cast<std::size_t>(kFlood + 1));
  LockoutFilter reader_filter(0);
  for (const auto& e : all) reader_filter.Accept(e);
  EXPECT_EQ(reader_filter.missed(), 0u);
}

TEST_F(FakeBusTest, LockoutCountsABouncingRelay) {
  constexpr Nanos kLockout = 200 * kNanosPerMilli;
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok());
  auto input = OpenEdgeSource(Config(EdgeSelect::kRising));
  ASSERT_TRUE(input.ok());
  // Contact closes and bounces: five rising edges back to back, then a second closure after the lockout.
  std::vector<Nanos> rising;
  for (int i = 0; i < 5; ++i) {
    rising.push_back(*(*master)->Drive(true));
    ASSERT_TRUE((*master)->Drive(false).ok());
  }
  ASSERT_LT(rising.back() - rising.front(), kLockout)
      << "precondition: the bounce burst must fit the lockout";
  ::usleep(static_cast<useconds_t>(kLockout / kNanosPerMicro) + 10000);
  rising.push_back(*(*master)->Drive(true));

  std::vector<EdgeEvent> events;
  ASSERT_TRUE((*input)->ReadEvents(&events).ok());
  ASSERT_EQ(events.size(), 6u);
  LockoutFilter filter(kLockout);
  std::vector<Nanos> accepted;
  for (const auto& e : events) {
    if (filter.Accept(e)) accepted.push_back(e.timestamp);
  }
  EXPECT_EQ(accepted, (std::vector<Nanos>{rising.front(), rising.back()}));
  EXPECT_EQ(filter.locked_out(), 4u);
  EXPECT_EQ(filter.missed(), 0u);
}

TEST_F(FakeBusTest, ANodeRunningAsAnotherUserSubscribes) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to run a child as another user";
  constexpr uid_t kNobody = 65534;
  int up[2];
  ASSERT_EQ(::pipe(up), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(up[0]);
    if (::setgid(kNobody) != 0 || ::setuid(kNobody) != 0) _exit(7);
    auto source = OpenEdgeSource(Config(EdgeSelect::kRising));  // first on the line: creates its files
    if (!source.ok()) _exit(3);
    ReceiveAndReport(**source, up[1], 1);
    source->reset();
    _exit(0);
  }
  ::close(up[1]);
  Child child;
  child.pid = pid;
  child.from_child.reset(up[0]);
  children_.push_back(std::move(child));
  WaitForSubscribers(1);
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok()) << master.error().message();
  const auto t = (*master)->Drive(true);
  ASSERT_TRUE(t.ok());
  const std::vector<EdgeEvent> got = CollectReport(children_[0].from_child.get());
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].timestamp, *t);
  EXPECT_EQ(ExitCode(pid), 0);
  children_.clear();
}

TEST_F(FakeBusTest, DeadSubscribersSocketIsRemoved) {
  for (int i = 0; i < 2; ++i) {
    Spawn(Config(), [](EdgeSource&, int up, int) {
      SendByteOrExit(up);
      ::pause();  // killed with SIGKILL: its destructor never runs
    });
  }
  for (auto& child : children_) {
    char c;
    ASSERT_EQ(::read(child.from_child.get(), &c, 1), 1);
  }
  const std::string dir = bus_ + "/trigger.d";
  ASSERT_EQ(SocketFiles(dir).size(), 2u);
  for (auto& child : children_) {
    ::kill(child.pid, SIGKILL);
    ::waitpid(child.pid, nullptr, 0);
  }
  children_.clear();
  EXPECT_EQ(SocketFiles(dir).size(), 2u) << "a killed process leaves its socket behind";

  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok());
  ASSERT_TRUE((*master)->Drive(true).ok());
  EXPECT_TRUE(SocketFiles(dir).empty()) << "driving an edge should have removed the dead sockets";
}

TEST_F(FakeBusTest, CountingSubscribersRemovesDeadOnesToo) {
  Spawn(Config(), [](EdgeSource&, int up, int) {
    SendByteOrExit(up);
    ::pause();
  });
  char c;
  ASSERT_EQ(::read(children_[0].from_child.get(), &c, 1), 1);
  auto live = OpenEdgeSource(Config());
  ASSERT_TRUE(live.ok());
  EXPECT_EQ(*CountFakeBusSubscribers(bus_, "trigger"), 2u);
  ::kill(children_[0].pid, SIGKILL);
  ::waitpid(children_[0].pid, nullptr, 0);
  children_.clear();
  EXPECT_EQ(*CountFakeBusSubscribers(bus_, "trigger"), 1u);
  EXPECT_EQ(SocketFiles(bus_ + "/trigger.d").size(), 1u);
}

TEST_F(FakeBusTest, DestroyingTheSourceRemovesItsSocket) {
  const std::string dir = bus_ + "/trigger.d";
  {
    auto source = OpenEdgeSource(Config());
    ASSERT_TRUE(source.ok());
    EXPECT_EQ(SocketFiles(dir).size(), 1u);
  }
  EXPECT_TRUE(SocketFiles(dir).empty());
}

TEST_F(FakeBusTest, BusesAndLinesAreIndependent) {
  const std::string other = bus_ + "-b";
  ASSERT_TRUE(CreateFakeBus(other).ok());
  LineConfig other_config = Config();
  other_config.bus_path = other;
  LineConfig other_line = Config();
  other_line.line = "gate";
  auto here = OpenEdgeSource(Config());
  auto there = OpenEdgeSource(other_config);
  auto gate = OpenEdgeSource(other_line);
  ASSERT_TRUE(here.ok() && there.ok() && gate.ok());
  auto master = OpenOutputLine(other_config);
  ASSERT_TRUE(master.ok());
  ASSERT_TRUE((*master)->Drive(true).ok());
  std::vector<EdgeEvent> here_events;
  std::vector<EdgeEvent> there_events;
  std::vector<EdgeEvent> gate_events;
  ASSERT_TRUE((*here)->ReadEvents(&here_events).ok());
  ASSERT_TRUE((*there)->ReadEvents(&there_events).ok());
  ASSERT_TRUE((*gate)->ReadEvents(&gate_events).ok());
  EXPECT_TRUE(here_events.empty());
  EXPECT_TRUE(gate_events.empty());
  EXPECT_EQ(there_events.size(), 1u);
  master->reset();
  there->reset();
  EXPECT_TRUE(RemoveFakeBus(other).ok());
}

TEST_F(FakeBusTest, OneDriverPerLine) {
  auto first = OpenOutputLine(Config());
  ASSERT_TRUE(first.ok());
  auto second = OpenOutputLine(Config());
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().code(), Errc::kUnavailable);
  EXPECT_NE(second.error().message().find("already driven"), std::string::npos);
  first->reset();
  EXPECT_TRUE(OpenOutputLine(Config()).ok()) << "the line is free again once the first driver is gone";
}

TEST_F(FakeBusTest, TheLevelSurvivesTheMaster) {
  {
    auto master = OpenOutputLine(Config());
    ASSERT_TRUE(master.ok());
    ASSERT_TRUE((*master)->Drive(true).ok());
  }
  auto input = OpenEdgeSource(Config());
  ASSERT_TRUE(input.ok());
  EXPECT_TRUE(*(*input)->Level());
  // A new master starts by driving the line inactive, which is an edge, numbered after the old ones.
  auto master = OpenOutputLine(Config());
  ASSERT_TRUE(master.ok());
  std::vector<EdgeEvent> events;
  ASSERT_TRUE((*input)->ReadEvents(&events).ok());
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].edge, Edge::kFalling);
  EXPECT_EQ(events[0].sequence, 2u);
}

TEST(FakeBusErrorsTest, MissingBusIsUnavailableAndSaysHowToCreateIt) {
  LineConfig config;
  config.bus_path = "/tmp/crg-missing-" + std::to_string(::getpid());
  for (const Error& error : {OpenEdgeSource(config).error(), OpenOutputLine(config).error()}) {
    EXPECT_EQ(error.code(), Errc::kUnavailable);
    EXPECT_NE(error.message().find(config.bus_path), std::string::npos) << error.message();
    EXPECT_NE(error.message().find("mkdir -p"), std::string::npos) << error.message();
  }
  EXPECT_FALSE(std::filesystem::exists(config.bus_path)) << "opening must not create the bus";
}

TEST(FakeBusErrorsTest, CreateIsIdempotentAndRemoveRefusesOtherDirectories) {
  const std::string bus = "/tmp/crg-create-" + std::to_string(::getpid()) + "/nested/bus";
  ASSERT_TRUE(CreateFakeBus(bus).ok());
  ASSERT_TRUE(CreateFakeBus(bus).ok());
  const std::string plain = "/tmp/crg-create-" + std::to_string(::getpid()) + "/nested";
  const Status refused = RemoveFakeBus(plain);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message().find("marker"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(bus));
  EXPECT_TRUE(RemoveFakeBus(bus).ok());
  EXPECT_FALSE(std::filesystem::exists(bus));
  EXPECT_TRUE(RemoveFakeBus(bus).ok()) << "removing a missing bus is not an error";
  std::filesystem::remove_all("/tmp/crg-create-" + std::to_string(::getpid()));
}

TEST(FakeBusErrorsTest, OverlongSocketPathIsAClearError) {
  const std::string bus = "/tmp/crg-long-" + std::to_string(::getpid()) + "/" + std::string(100, 'x');
  ASSERT_TRUE(CreateFakeBus(bus).ok());
  LineConfig config;
  config.bus_path = bus;
  const auto source = OpenEdgeSource(config);
  ASSERT_FALSE(source.ok());
  EXPECT_NE(source.error().message().find("shorter bus_path"), std::string::npos) << source.error().message();
  EXPECT_TRUE(RemoveFakeBus(bus).ok());
  std::filesystem::remove_all("/tmp/crg-long-" + std::to_string(::getpid()));
}

TEST(FakeBusErrorsTest, BadLineNamesAreRejected) {
  LineConfig config;
  config.bus_path = "/tmp";
  for (const char* bad : {"", ".hidden", "a/b", "sp ace"}) {
    config.line = bad;
    const auto source = OpenEdgeSource(config);
    ASSERT_FALSE(source.ok()) << bad;
    EXPECT_EQ(source.error().code(), Errc::kInvalidArgument);
  }
}

}  // namespace
}  // namespace camrig
