// camrig-calib: ChArUco board, intrinsics, window pose, pixels -> mm, merge (see calib/cli.h).
// CLI11's inlined string splitting trips GCC 12's -Wnull-dereference (a false positive in its code).
#include <iostream>

#include "calib/cli.h"
#include "common/cli.h"
#include "common/version.h"

int main(int argc, char** argv) {
  CLI::App app{"camrig-calib: calibrate camrig cameras and map DIC results from pixels to millimetres"};
  bool version = false;
  app.add_flag("--version", version, "Print the version and exit");
  app.require_subcommand(0, 1);
  int exit_code = 0;
  camrig::calib::AddBoardCommand(app, exit_code);
  camrig::calib::AddIntrinsicsCommand(app, exit_code);
  camrig::calib::AddPoseCommand(app, exit_code);
  camrig::calib::AddTransformCommand(app, exit_code);
  camrig::calib::AddMergeCommand(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // prints help or the parse error
    return code == 0 ? 0 : 2;
  }
  if (version) {
    std::cout << "camrig-calib " << camrig::VersionString() << "\n";
    return 0;
  }
  if (app.get_subcommands().empty()) {
    std::cerr << app.help();
    return 2;
  }
  return exit_code;
}
