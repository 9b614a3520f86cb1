// camrig-node: the capture daemon on every camera node (see capture/node_daemon.h).
// Exit codes: 0 ok, 2 bad config or flags, 1 runtime failure.
// CLI11's inlined string splitting trips GCC 12's -Wnull-dereference (a false positive in its code).
#include <cstdio>
#include <iostream>

#include "capture/environment_check.h"
#include "capture/node_config.h"
#include "capture/node_daemon.h"
#include "capture/rig_budget.h"
#include "common/cli.h"
#include "common/log.h"
#include "common/version.h"

int main(int argc, char** argv) {
  CLI::App app{"camrig-node: saves the camera frame taken at each trigger edge, with its metadata"};
  std::string config_path;
  std::string log_level;
  bool check_config = false;
  bool version = false;
  app.add_option("--config,-c", config_path, "node config file (YAML)");
  app.add_flag("--check-config", check_config, "validate the config and the environment it names, then exit");
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error|critical|off (overrides the config)")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  app.add_flag("--version", version, "print the version and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (version) {
    std::cout << "camrig-node " << camrig::VersionString() << "\n";
    return 0;
  }
  if (config_path.empty()) {
    std::cerr << "camrig-node: --config FILE is required\n";
    return 2;
  }

  auto config = camrig::LoadNodeConfig(config_path);
  if (!config.ok()) {
    std::cerr << "camrig-node: " << config.error().message() << "\n";
    return 2;
  }
  camrig::InitLogging("camrig-node", log_level.empty() ? config->log_level : log_level);

  if (check_config) {
    const auto problems = camrig::CheckNodeEnvironment(*config);
    for (const auto& p : problems) std::cerr << "camrig-node: " << config_path << ": " << p << "\n";
    // Budget warnings are advice (frames would be dropped under load), not a failed check.
    const camrig::RigBudget budget = camrig::MeasureRigBudget(*config);
    for (const auto& s : budget.statements)
      std::cout << "camrig-node: " << config_path << ": budget: " << s << "\n";
    for (const auto& w : budget.warnings)
      std::cerr << "camrig-node: " << config_path << ": WARNING: " << w << "\n";
    if (!problems.empty()) return 1;
    std::cout << "camrig-node: " << config_path << ": config and environment OK\n";
    return 0;
  }

  camrig::NodeDaemon daemon(std::move(*config));
  if (camrig::Status s = daemon.Init(); !s.ok()) {
    std::cerr << "camrig-node: " << s.error().message() << "\n";
    return 1;
  }
  if (camrig::Status s = daemon.Run(); !s.ok()) {
    std::cerr << "camrig-node: " << s.error().message() << "\n";
    return 1;
  }
  return 0;
}
