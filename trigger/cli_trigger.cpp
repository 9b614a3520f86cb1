#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "trigger/cli.h"
#include "trigger/fire.h"
#include "trigger/rig_config.h"
#include "trigger/stop_signal.h"

namespace camrig::trigger {

std::string DefaultRigPath() {
  const char* env = std::getenv("CAMRIG_RIG");
  return env != nullptr && *env != '\0' ? env : "/etc/camrig/rig.yaml";
}

namespace {

struct TriggerFlags {
  std::string rig = DefaultRigPath();
  std::string bus;   // fake bus override
  std::string line;  // line name override
  bool single = false;
  int count = 0;
  double rate_hz = 0;
  double width_ms = 0;
  double gate_s = 0;
  bool no_realtime = false;
  bool json = false;
};

int RunTrigger(const TriggerFlags& flags, CLI::App& command) {
  LineConfig line;
  TriggerDefaults defaults;
  if (flags.bus.empty() || command.count("--rig") > 0) {
    Expected<RigConfig> rig = LoadRigConfig(flags.rig);
    if (!rig.ok()) {
      std::cerr << "camrig trigger: " << rig.error().message() << "\n";
      return 2;
    }
    line = rig->output;
    defaults = rig->trigger;
  }
  if (!flags.bus.empty()) {
    line.backend = "fake";
    line.bus_path = flags.bus;
  }
  if (!flags.line.empty()) line.line = flags.line;

  const int modes =
      (flags.single ? 1 : 0) + (command.count("--count") > 0 ? 1 : 0) + (flags.gate_s > 0 ? 1 : 0);
  if (modes > 1) {
    std::cerr << "camrig trigger: --single, --count and --gate-s exclude each other\n";
    return 2;
  }
  Expected<PulsePlan> plan = Error(Errc::kInternal, "no plan");
  if (command.count("--gate-s") > 0) {
    plan = MakeGatePlan(flags.gate_s);
  } else {
    const int count = flags.single ? 1 : command.count("--count") > 0 ? flags.count : defaults.count;
    const double rate = command.count("--rate") > 0 ? flags.rate_hz : defaults.rate_hz;
    const double width = command.count("--width-ms") > 0 ? flags.width_ms : defaults.width_ms;
    plan = MakePulsePlan(count, rate, width);
  }
  if (!plan.ok()) {
    std::cerr << "camrig trigger: " << plan.error().message() << "\n";
    return 2;
  }
  const bool realtime = defaults.realtime && !flags.no_realtime;
  Expected<FireResult> fired = FirePlan(line, *plan, realtime, InstallStopHandlers());
  if (!fired.ok()) {
    std::cerr << "camrig trigger: " << fired.error().message() << "\n";
    return 1;
  }
  if (flags.json) {
    std::cout << FireResultToJson(*fired).dump(2) << "\n";
  } else {
    std::cout << FormatFireResult(*fired);
  }
  return fired->train.interrupted ? 1 : 0;
}

}  // namespace

void AddTriggerCommand(CLI::App& app, int& exit_code) {
  auto flags = std::make_shared<TriggerFlags>();
  CLI::App* command = app.add_subcommand(
      "trigger", "Drive the trigger output line: one pulse, a train of pulses, or a gate (line held high)");
  command->add_option("--rig", flags->rig, "Rig config (output line and defaults)")->capture_default_str();
  command->add_option("--bus", flags->bus,
                      "Use the fake GPIO bus in this directory instead of the rig's output");
  command->add_option("--line", flags->line, "Output line name (overrides the rig config)");
  command->add_flag("--single", flags->single, "One pulse");
  command->add_option("--count", flags->count, "Number of pulses")->check(CLI::Range(1, 100'000'000));
  command->add_option("--rate", flags->rate_hz, "Pulses per second")->check(CLI::PositiveNumber);
  command->add_option("--width-ms", flags->width_ms, "Pulse width in milliseconds")
      ->check(CLI::PositiveNumber);
  command->add_option("--gate-s", flags->gate_s, "Hold the line high this many seconds (gated video)")
      ->check(CLI::PositiveNumber);
  command->add_flag("--no-realtime", flags->no_realtime, "Do not try SCHED_FIFO + mlockall");
  command->add_flag("--json", flags->json, "Timing report as JSON");
  command->callback([flags, command, &exit_code] { exit_code = RunTrigger(*flags, *command); });
}

}  // namespace camrig::trigger
