// The timing contract: each stamp conversion against the documented semantics, and the synthetic
// sensor (stamping options, crystal error, control latency, external trigger) against the truth its
// schedule knows.
#include "camera/frame_timing.h"

#include <gtest/gtest.h>
#include <poll.h>

#include <chrono>
#include <iostream>
#include <thread>

#include "camera/synthetic_camera.h"
#include "gpio/fake_bus.h"
#include "tests/support/temp_dir_test.h"

namespace camrig {
namespace {

constexpr Nanos kExposure = 5'000'000;  // 5 ms
constexpr Nanos kLine = 18'904;         // IMX219
constexpr int kRows = 2464;

StampConversion Conversion(StampEvent event, StampClock clock = StampClock::kMonotonic) {
  StampConversion c;
  c.event = event;
  c.clock = clock;
  return c;
}

// A frame whose first row exposes from t = 1 s to 1 s + 5 ms; its readout starts at 1.005 s and its last
// row is read out at 1.005 s + 2464 lines.
constexpr Nanos kStart = kNanosPerSecond;

TEST(ConvertFrameStamp, ExposureStartIsTheStart) {
  auto t = ConvertFrameStamp(kStart, Conversion(StampEvent::kExposureStart), kExposure, kLine, kRows, 0);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->exposure_start, kStart);
  EXPECT_EQ(t->exposure_end, kStart + kExposure);
}

TEST(ConvertFrameStamp, RaspberryPiFrameStartIsTheEndOfTheFirstRowExposure) {
  auto t = ConvertFrameStamp(kStart + kExposure, Conversion(StampEvent::kReadoutStart), kExposure, kLine,
                             kRows, 0);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->exposure_start, kStart);
  EXPECT_EQ(t->exposure_end, kStart + kExposure);
}

TEST(ConvertFrameStamp, EndOfFrameIsAfterTheLastRowsReadout) {
  const Nanos eof = kStart + kExposure + kRows * kLine;
  auto t = ConvertFrameStamp(eof, Conversion(StampEvent::kReadoutEnd), kExposure, kLine, kRows, 0);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->exposure_start, kStart);
}

TEST(ConvertFrameStamp, BoottimeOffsetIsSubtracted) {
  const Nanos suspended = 3 * kNanosPerSecond;  // BOOTTIME runs ahead by the time spent suspended
  auto t =
      ConvertFrameStamp(kStart + suspended, Conversion(StampEvent::kExposureStart, StampClock::kBoottime),
                        kExposure, kLine, kRows, suspended);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->exposure_start, kStart);
}

TEST(ConvertFrameStamp, RowMidpointsFollowTheRollingShutter) {
  auto t = ConvertFrameStamp(kStart, Conversion(StampEvent::kExposureStart), kExposure, kLine, kRows, 0);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->first_row_midpoint(), kStart + 2'500'000);
  // Row 2463 starts 2463 lines later: 46.56 ms after row 0 for the IMX219's full frame.
  EXPECT_EQ(t->last_row_midpoint(), kStart + 2'500'000 + 2463 * kLine);
}

TEST(ConvertFrameStamp, DequeueTimeIsRefused) {
  auto t = ConvertFrameStamp(kStart, Conversion(StampEvent::kDequeue), kExposure, kLine, kRows, 0);
  EXPECT_FALSE(t.ok());
  EXPECT_FALSE(Conversion(StampEvent::kDequeue).exposure_known());
  EXPECT_NE(DescribeConversion(Conversion(StampEvent::kDequeue)).find("NOT claimed"), std::string::npos);
}

TEST(BoottimeOffset, IsNonNegativeAndStable) {
  const Nanos a = BoottimeOffset();
  const Nanos b = BoottimeOffset();
  EXPECT_GE(a, -kNanosPerMilli);
  EXPECT_LT(std::abs(a - b), kNanosPerMilli);  // no suspend between two reads
}

// --- the synthetic sensor ---

std::unique_ptr<SyntheticCamera> MakeCamera(const std::string& synthetic, double fps = 50,
                                            int exposure_us = 2000) {
  const std::string yaml =
      "camera:\n  backend: synthetic\n  width: 160\n  height: 120\n  frame_rate: " + std::to_string(fps) +
      "\n  exposure_us: " + std::to_string(exposure_us) +
      "\n  synthetic:\n    speckle: {density_per_mm2: 0.5, region_mm: [0, 0, 40, 30]}\n" + synthetic;
  auto root = LoadYamlString(yaml, "node.yaml");
  EXPECT_TRUE(root.ok());
  auto camera_node = root->Child("camera");
  CameraSettings settings;
  const Status parsed = ParseCameraSettings(*camera_node, &settings);
  EXPECT_TRUE(parsed.ok()) << parsed.error().message();
  auto camera = SyntheticCamera::Create(settings);
  EXPECT_TRUE(camera.ok()) << camera.error().message();
  return camera.ok() ? std::move(*camera) : nullptr;
}

std::vector<Frame> Collect(Camera& camera, std::size_t count, int timeout_s = 20) {
  std::vector<Frame> frames;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  while (frames.size() < count && std::chrono::steady_clock::now() < give_up) {
    pollfd pfd{camera.fd(), POLLIN, 0};
    if (poll(&pfd, 1, 200) <= 0) continue;
    std::vector<Frame> batch;
    EXPECT_TRUE(camera.DequeueFrames(&batch).ok());
    for (auto& f : batch) frames.push_back(std::move(f));
  }
  return frames;
}

class SyntheticStamping : public ::testing::TestWithParam<const char*> {};

TEST_P(SyntheticStamping, ConvertedStampIsTheTrueExposureStart) {
  auto camera =
      MakeCamera(std::string("    jitter_ns: 0\n    phase_ns: 1000000\n    stamp: ") + GetParam() + "\n");
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->Start().ok());
  const auto frames = Collect(*camera, 5);
  ASSERT_GE(frames.size(), 5u);
  for (const Frame& f : frames) {
    const Nanos truth = camera->TrueExposureStart(f.metadata.sequence);
    ASSERT_NE(truth, 0);
    EXPECT_EQ(f.metadata.sensor_timestamp, truth) << GetParam() << " frame " << f.metadata.sequence;
    EXPECT_EQ(f.metadata.timing.exposure_start, truth);
    EXPECT_EQ(f.metadata.timing.exposure_end, truth + 2'000'000);
    EXPECT_EQ(f.metadata.timing.rows, 120);
    EXPECT_EQ(f.metadata.timing.last_row_midpoint() - f.metadata.timing.first_row_midpoint(), 119 * 18'904);
  }
  EXPECT_NE(camera->Describe().find("stamps: "), std::string::npos);
  ASSERT_TRUE(camera->Stop().ok());
}

INSTANTIATE_TEST_SUITE_P(Stamps, SyntheticStamping,
                         ::testing::Values("exposure-start", "frame-start", "end-of-frame"));

TEST(SyntheticSensor, CrystalErrorStretchesEveryFrame) {
  auto camera = MakeCamera("    jitter_ns: 0\n    phase_ns: 0\n    crystal_ppm: 500\n");
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->Start().ok());
  const auto frames = Collect(*camera, 6);
  ASSERT_TRUE(camera->Stop().ok());
  ASSERT_GE(frames.size(), 6u);
  const Nanos nominal = camera->frame_duration();
  const Nanos expected = nominal + nominal / 2000;  // +500 ppm
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const auto& a = frames[i - 1].metadata;
    const auto& b = frames[i].metadata;
    EXPECT_EQ(b.sensor_timestamp - a.sensor_timestamp,
              expected * static_cast<Nanos>(b.sequence - a.sequence));
    EXPECT_EQ(b.frame_duration, nominal);  // the sensor reports what it thinks it runs at
  }
}

TEST(SyntheticSensor, CrystalSpreadIsDrawnPerSeed) {
  auto a = MakeCamera("    crystal_ppm_spread: 50\n    seed: 1\n");
  auto b = MakeCamera("    crystal_ppm_spread: 50\n    seed: 2\n");
  auto c = MakeCamera("    crystal_ppm_spread: 50\n    seed: 1\n");
  ASSERT_TRUE(a && b && c);
  EXPECT_LE(std::abs(a->crystal_ppm()), 50.0);
  EXPECT_LE(std::abs(b->crystal_ppm()), 50.0);
  EXPECT_NE(a->crystal_ppm(), b->crystal_ppm());
  EXPECT_EQ(a->crystal_ppm(), c->crystal_ppm());
}

TEST(SyntheticSensor, FrameDurationTakesEffectAfterTheControlLatency) {
  // 10 fps, so that the call lands well inside the frame it was made in even on a loaded machine.
  auto camera = MakeCamera("    jitter_ns: 0\n    phase_ns: 0\n    control_latency_frames: 2\n", 10, 2000);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->Start().ok());
  auto first = Collect(*camera, 1);
  ASSERT_EQ(first.size(), 1u);
  const std::uint64_t k = first[0].metadata.sequence;  // delivered 4.3 ms into its 100 ms frame
  auto applied = camera->SetFrameDuration(80 * kNanosPerMilli);
  ASSERT_TRUE(applied.ok());
  EXPECT_EQ(*applied % 18'904, 0);  // whole lines
  auto frames = Collect(*camera, 5);
  ASSERT_TRUE(camera->Stop().ok());
  frames.insert(frames.begin(), first[0]);
  ASSERT_GE(frames.size(), 5u);
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const auto& a = frames[i - 1].metadata;
    const auto& b = frames[i].metadata;
    ASSERT_EQ(b.sequence, a.sequence + 1);
    const Nanos interval = b.sensor_timestamp - a.sensor_timestamp;
    // Frames k and k+1 keep the old duration; frame k+2 is the first with the new one.
    if (a.sequence < k + 2) {
      EXPECT_NE(interval, *applied) << "frame " << a.sequence;
    } else {
      EXPECT_EQ(interval, *applied) << "frame " << a.sequence;
    }
  }
}

class ExternalTrigger : public testing_support::TempDirTest {};

TEST_F(ExternalTrigger, EachPulseExposesOneFrameWithTheXtrRule) {
  const std::string bus = (dir_ / "bus").string();
  ASSERT_TRUE(CreateFakeBus(bus).ok());
  auto camera = MakeCamera("    stamp: frame-start\n    buffers: 8\n    external: {bus_path: " + bus +
                           ", line: trig, latency_ns: 7000, drop_pulses: [2], extra_frames: [3]}\n");
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->EnableExternalTrigger(true).ok());
  ASSERT_TRUE(camera->Start().ok());
  LineConfig out;
  out.backend = "fake";
  out.bus_path = bus;
  out.line = "trig";
  auto line = OpenFakeOutputLine(out);
  ASSERT_TRUE(line.ok());
  std::vector<Nanos> rising, falling;
  const Nanos width = 3 * kNanosPerMilli;
  for (int i = 0; i < 5; ++i) {
    auto up = (*line)->Drive(true);
    ASSERT_TRUE(up.ok());
    rising.push_back(*up);
    SleepUntil(*up + width);
    auto down = (*line)->Drive(false);
    ASSERT_TRUE(down.ok());
    falling.push_back(*down);
    SleepUntil(*up + 40 * kNanosPerMilli);
  }
  const auto frames = Collect(*camera, 5, 5);
  for (const auto& f : frames)
    std::cout << "frame " << f.metadata.sequence << " at " << f.metadata.sensor_timestamp - rising[0] << "\n";
  ASSERT_EQ(frames.size(), 5u);  // 5 pulses - 1 dropped + 1 extra
  const std::vector<int> pulse_of_frame = {0, 1, 3, -1, 4};
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& m = frames[i].metadata;
    if (pulse_of_frame[i] < 0) {
      EXPECT_GT(m.sensor_timestamp, rising[3] + width);  // the glitch frame, after pulse 3
      continue;
    }
    EXPECT_EQ(m.sensor_timestamp, rising[static_cast<std::size_t>(pulse_of_frame[i])] + 7000)
        << "frame " << i;
    // Exposure = the pulse's width as driven (>= 3 ms on a loaded machine) + 14.26 us.
    const int p = pulse_of_frame[i];
    EXPECT_EQ(m.timing.exposure_end - m.timing.exposure_start,
              falling[static_cast<std::size_t>(p)] - rising[static_cast<std::size_t>(p)] + 14'260);
  }
  line->reset();
  camera.reset();
  EXPECT_TRUE(RemoveFakeBus(bus).ok());
}

}  // namespace
}  // namespace camrig
