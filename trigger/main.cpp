// camrig: the master CLI of a camrig rig (trigger line, sessions, node status, verification, demo).
// Exit codes: 0 ok, 1 failure, 2 bad config or flags.
#include <csignal>

#include "trigger/cli.h"

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);  // a node closing its connection must not kill the CLI
  CLI::App app{"camrig: trigger, arm, check and verify a camrig rig"};
  app.require_subcommand(1);
  int exit_code = 0;
  camrig::trigger::AddTriggerCommand(app, exit_code);
  camrig::trigger::AddArmCommand(app, exit_code);
  camrig::trigger::AddStopCommand(app, exit_code);
  camrig::trigger::AddStatusCommand(app, exit_code);
  camrig::trigger::AddVerifyCommand(app, exit_code);
  camrig::trigger::AddDemoCommand(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  return exit_code;
}
