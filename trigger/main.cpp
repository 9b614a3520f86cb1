// camrig: the master CLI of a camrig rig (trigger line, sessions, node status, verification, demo).
// Exit codes: 0 ok, 1 failure, 2 bad config or flags.
#include <csignal>
#include <iostream>

#include "common/version.h"
#include "trigger/cli.h"

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);  // a node closing its connection must not kill the CLI
  CLI::App app{"camrig: trigger, arm, check and verify a camrig rig"};
  bool version = false;
  app.add_flag("--version", version, "Print the version and exit");
  app.require_subcommand(0, 1);
  int exit_code = 0;
  camrig::trigger::AddTriggerCommand(app, exit_code);
  camrig::trigger::AddFireCommand(app, exit_code);
  camrig::trigger::AddArmCommand(app, exit_code);
  camrig::trigger::AddStopCommand(app, exit_code);
  camrig::trigger::AddStatusCommand(app, exit_code);
  camrig::trigger::AddVerifyCommand(app, exit_code);
  camrig::trigger::AddDemoCommand(app, exit_code);
  camrig::trigger::AddSimCommand(app, exit_code);
  camrig::trigger::AddAimCommands(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (version) {
    std::cout << "camrig " << camrig::VersionString() << "\n";
    return 0;
  }
  if (app.get_subcommands().empty()) {
    std::cerr << app.help();
    return 2;
  }
  return exit_code;
}
