// bench_pulse_train: how close to its deadlines the master drives a regular trigger train, with plain
// clock_nanosleep(TIMER_ABSTIME) (MonotonicWaiter) against sleep-then-spin (SpinWaiter), in one run.
//
//   1. wake lateness: the waiter alone (CLOCK_MONOTONIC read right after WaitUntil - deadline);
//   2. drive error: RunSchedule on a fake-bus output line (no subscribers): OutputLine::Drive's stamp -
//      deadline, rising and falling edges, as `camrig trigger` reports it.
//
// Usage: bench_pulse_train [--rate 30] [--pulses 300] [--margin-us 500]
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

// CLI11's inlined string splitting trips GCC 12's -Wnull-dereference (a false positive in its code).
#include "common/cli.h"
#include "gpio/fake_bus.h"
#include "gpio/gpio.h"
#include "trigger/pulse_train.h"
#include "trigger/spin_waiter.h"

namespace camrig {
namespace {
namespace fs = std::filesystem;

void PrintRow(const char* what, const char* waiter, const TimingSummary& s) {
  std::printf("| %-28s | %-22s | %7zu | %9.2f | %9.2f | %9.2f | %9.2f |\n", what, waiter, s.samples, s.min_us,
              s.median_us, s.p99_us, s.max_us);
}

TimingSummary WakeLateness(DeadlineWaiter& waiter, Nanos period, int pulses) {
  std::vector<double> late_us;
  const Nanos start = MonotonicNow() + 20 * kNanosPerMilli;
  for (int i = 0; i < pulses; ++i) {
    const Nanos deadline = start + i * period;
    waiter.WaitUntil(deadline);
    late_us.push_back(static_cast<double>(MonotonicNow() - deadline) / 1e3);
  }
  return SummarizeMicros(std::move(late_us));
}

Expected<TimingSummary> DriveError(DeadlineWaiter& waiter, const LineConfig& line, const PulsePlan& plan) {
  CAMRIG_ASSIGN_OR_RETURN(std::unique_ptr<OutputLine> output, OpenOutputLine(line));
  const std::vector<LevelChange> schedule = BuildSchedule(plan, MonotonicNow() + 20 * kNanosPerMilli);
  CAMRIG_ASSIGN_OR_RETURN(const PulseTrainResult train, RunSchedule(*output, waiter, schedule));
  return SummarizeDriveErrors(train.drives);
}

int Main(int argc, char** argv) {
  CLI::App app{"bench_pulse_train: trigger train timing, clock_nanosleep vs sleep-then-spin"};
  double rate_hz = 30.0;
  int pulses = 300;
  double margin_us = 500.0;
  app.add_option("--rate", rate_hz, "Train rate (Hz)")->check(CLI::Range(0.1, 1000.0));
  app.add_option("--pulses", pulses, "Pulses per case")->check(CLI::Range(1, 1'000'000));
  app.add_option("--margin-us", margin_us, "SpinWaiter: wake this long before the deadline")
      ->check(CLI::Range(1.0, 100'000.0));
  CLI11_PARSE(app, argc, argv);

  const fs::path bus = fs::temp_directory_path() / ("camrig-bench-train-" + std::to_string(getpid()));
  if (Status s = CreateFakeBus(bus.string()); !s.ok()) {
    std::fprintf(stderr, "%s\n", s.error().message().c_str());
    return 1;
  }
  LineConfig line;
  line.backend = "fake";
  line.bus_path = bus.string();
  line.line = "trigger";
  Expected<PulsePlan> plan = MakePulsePlan(pulses, rate_hz, 5.0);
  if (!plan.ok()) {
    std::fprintf(stderr, "%s\n", plan.error().message().c_str());
    return 1;
  }
  const Nanos margin = static_cast<Nanos>(margin_us * 1e3);
  char spin_name[48];
  std::snprintf(spin_name, sizeof spin_name, "sleep + spin %.0f us", margin_us);
  std::printf("| %-28s | %-22s | %7s | %9s | %9s | %9s | %9s |\n", "measurement (us late)", "waiter",
              "samples", "min", "median", "p99", "max");
  std::printf(
      "|------------------------------|------------------------|---------|-----------|-----------|-----------"
      "|"
      "-----------|\n");
  int failures = 0;
  // Alternating cases, so a change in machine load hits both alike.
  for (int round = 0; round < 2; ++round) {
    MonotonicWaiter plain(nullptr);
    SpinWaiter spin(nullptr, margin);
    PrintRow("wake lateness", "clock_nanosleep", WakeLateness(plain, plan->period, pulses));
    PrintRow("wake lateness", spin_name, WakeLateness(spin, plan->period, pulses));
    for (DeadlineWaiter* waiter :
         {static_cast<DeadlineWaiter*>(&plain), static_cast<DeadlineWaiter*>(&spin)}) {
      Expected<TimingSummary> drive = DriveError(*waiter, line, *plan);
      if (!drive.ok()) {
        std::fprintf(stderr, "%s\n", drive.error().message().c_str());
        ++failures;
        continue;
      }
      PrintRow("drive error (fake bus)", waiter == &plain ? "clock_nanosleep" : spin_name, *drive);
    }
    std::fflush(stdout);
  }
  (void)RemoveFakeBus(bus.string());
  return failures == 0 ? 0 : 1;
}

}  // namespace
}  // namespace camrig

int main(int argc, char** argv) {
  return camrig::Main(argc, argv);
}
