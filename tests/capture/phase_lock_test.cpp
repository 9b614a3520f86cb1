// The phase-lock loop alone, against a simulated sensor written here (crystal error, whole-line frame
// durations, control latency, timing jitter, minimum frame length): the truth is the simulated
// exposure times, not the controller's own arithmetic.
#include "capture/phase_lock.h"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <random>

namespace camrig {
namespace {

constexpr Nanos kLine = 18'904;
constexpr Nanos kTrigger = 33'333'333;  // 30 Hz train
constexpr Nanos kExposure = 5'000'000;

struct SimSensor {
  double ppm = 0;
  int latency = 2;  // frames from a request to the frame whose duration it sets
  Nanos jitter = 5'000;
  Nanos min_duration = 1264 * kLine;
  std::deque<Nanos> pipeline;  // durations already latched, oldest first
  Nanos next_start = 0;
  std::uint64_t sequence = 0;
  std::mt19937_64 rng{7};

  Nanos Quantise(Nanos d) const { return std::max(min_duration, (d + kLine / 2) / kLine * kLine); }
  // Exposes the next frame; its duration is the request latched `latency` frames ago.
  FrameMetadata NextFrame() {
    if (pipeline.empty()) pipeline.assign(static_cast<std::size_t>(latency), Quantise(kTrigger));
    const Nanos duration = pipeline.front();
    pipeline.pop_front();
    FrameMetadata m;
    m.sequence = sequence++;
    const Nanos start = next_start + static_cast<Nanos>(std::normal_distribution<double>(0, jitter)(rng));
    m.SetTiming({start, start + kExposure, kLine, 1232});
    m.frame_duration = duration;
    next_start += duration + static_cast<Nanos>(std::llround(static_cast<double>(duration) * ppm * 1e-6));
    return m;
  }
  Nanos Request(Nanos d) {
    const Nanos applied = Quantise(d);
    pipeline.push_back(applied);
    return applied;
  }
};

PhaseLockOptions Options() {
  PhaseLockOptions o;
  o.nominal_frame_duration = kTrigger;
  o.align_offset = kExposure / 2;
  o.min_frame_duration = 1264 * kLine;
  o.max_frame_duration = 10 * kTrigger;
  return o;
}

// Runs `frames` frames against a train of edges at edge0 + i * period (edges delivered before the frames
// that follow them). Returns the true |centre - nearest edge| of each frame.
std::vector<Nanos> RunTrain(PhaseLock& lock, SimSensor& sensor, Nanos edge0, int frames,
                            Nanos period = kTrigger, bool edges = true, Nanos* next_edge_io = nullptr) {
  std::vector<Nanos> errors;
  Nanos next_edge = next_edge_io && *next_edge_io ? *next_edge_io : edge0;
  for (int i = 0; i < frames; ++i) {
    const FrameMetadata frame = sensor.NextFrame();
    const Nanos centre = frame.timing.exposure_start + kExposure / 2;
    // Edges up to this frame's readout have been seen by the time it is delivered.
    const Nanos delivered = frame.timing.exposure_end + 1232 * kLine;
    while (edges && next_edge <= delivered) {
      lock.OnEdge(next_edge);
      next_edge += period;
    }
    lock.OnTime(delivered);
    const Nanos nearest =
        edge0 + period * static_cast<Nanos>(
                             std::llround(static_cast<double>(centre - edge0) / static_cast<double>(period)));
    errors.push_back(std::abs(centre - nearest));
    if (auto request = lock.OnFrame(frame)) lock.OnApplied(*request, sensor.Request(*request));
  }
  if (next_edge_io) *next_edge_io = next_edge;
  return errors;
}

struct Case {
  double ppm;
  int latency;
  Nanos initial_phase;  // sensor frame start relative to the first edge
};

class PhaseLockConverges : public ::testing::TestWithParam<Case> {};

TEST_P(PhaseLockConverges, FromAnyPhaseWithDriftingCrystals) {
  const Case c = GetParam();
  SimSensor sensor;
  sensor.ppm = c.ppm;
  sensor.latency = c.latency;
  sensor.next_start = kNanosPerSecond + c.initial_phase - kExposure / 2;
  PhaseLock lock(Options());
  const auto errors = RunTrain(lock, sensor, kNanosPerSecond, 300);
  // Locked within 150 frames (5 s at 30 Hz); afterwards every frame within 60 us of its edge.
  EXPECT_EQ(lock.state(), PhaseLock::State::kLocked);
  for (std::size_t i = 150; i < errors.size(); ++i) EXPECT_LT(errors[i], 60'000) << "frame " << i;
  EXPECT_LT(std::abs(lock.last_phase_error()), 60'000);
}

INSTANTIATE_TEST_SUITE_P(WorstCases, PhaseLockConverges,
                         ::testing::Values(Case{50, 2, kTrigger / 2 - 1000},
                                           Case{-50, 2, -(kTrigger / 2 - 1000)},
                                           Case{50, 1, kTrigger / 2 - 1000},
                                           Case{-50, 3, kTrigger / 2 - 1000}, Case{0, 2, 1'000'000},
                                           Case{20, 3, -kTrigger / 4}));

TEST(PhaseLock, HoldsThePeriodWhileTheTrainPausesAndReacquires) {
  SimSensor sensor;
  sensor.ppm = 40;
  sensor.next_start = kNanosPerSecond + 7'000'000;
  PhaseLock lock(Options());
  Nanos next_edge = 0;
  RunTrain(lock, sensor, kNanosPerSecond, 200, kTrigger, true, &next_edge);
  ASSERT_EQ(lock.state(), PhaseLock::State::kLocked);
  // Pause: no edges for 150 frames (5 s). The loop holds the learnt period: the drift over the pause
  // stays far below the ~9 ms a free-running 40 ppm sensor drifts in 5 s without the integrator (200 us).
  const auto held = RunTrain(lock, sensor, kNanosPerSecond, 150, kTrigger, false);
  EXPECT_EQ(lock.state(), PhaseLock::State::kHolding);
  EXPECT_LT(held.back(), 150'000);
  // Restart at an arbitrary new phase: reacquiring, then locked again within 150 frames.
  const Nanos restart = sensor.next_start + 11'000'000;
  next_edge = restart;
  const auto after = RunTrain(lock, sensor, restart, 300, kTrigger, true, &next_edge);
  EXPECT_EQ(lock.state(), PhaseLock::State::kLocked);
  EXPECT_GE(lock.locks(), 2u);
  for (std::size_t i = 150; i < after.size(); ++i) EXPECT_LT(after[i], 60'000) << "frame " << i;
}

TEST(PhaseLock, AMissedEdgeKeepsThePeriod) {
  PhaseLock lock(Options());
  lock.OnEdge(0);
  lock.OnEdge(kTrigger);
  lock.OnEdge(3 * kTrigger);  // edge 2 missed
  lock.OnEdge(4 * kTrigger);
  EXPECT_EQ(lock.trigger_period(), kTrigger);
  EXPECT_EQ(lock.grid_spacing(), kTrigger);
}

TEST(PhaseLock, SlowTriggerGridIsAWholeNumberOfFrames) {
  PhaseLockOptions o = Options();
  o.nominal_frame_duration = 100'000'000;  // 10 fps camera, 2 Hz trigger: 5 frames per trigger
  PhaseLock lock(o);
  lock.OnEdge(0);
  lock.OnEdge(500'000'000);
  EXPECT_EQ(lock.grid_spacing(), 100'000'000);
}

TEST(PhaseLock, NoGridNoRequest) {
  PhaseLock lock(Options());
  FrameMetadata m;
  m.SetTiming({1000, 2000, 0, 1});
  EXPECT_FALSE(lock.OnFrame(m).has_value());
  lock.OnEdge(10);
  EXPECT_FALSE(lock.OnFrame(m).has_value());  // one edge is no period
  EXPECT_EQ(lock.state(), PhaseLock::State::kAcquiring);
}

}  // namespace
}  // namespace camrig
