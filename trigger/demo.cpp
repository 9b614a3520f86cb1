#include "trigger/demo.h"

#include <cstdio>
#include <iostream>

#include "trigger/fire.h"
#include "trigger/local_rig.h"
#include "trigger/node_client.h"
#include "trigger/verify.h"

namespace camrig {
namespace {

void Say(const std::string& what) {
  std::cout << "camrig demo: " << what << std::endl;
}

Status RunRig(const DemoOptions& options, const std::atomic<bool>* stop, LocalRig& rig) {
  CAMRIG_RETURN_IF_ERROR(rig.Prepare());
  Say("node binary " + rig.node_binary());
  char what[256];
  std::snprintf(
      what, sizeof what,
      "starting %zu nodes: %dx%d synthetic cameras, 2x2 over a %.0f x %.0f mm speckle plane from %.0f mm;"
      " logs in %s",
      rig.cameras().size(), options.width, options.height, kLocalPlaneWidthMm, kLocalPlaneHeightMm,
      rig.standoff_mm(), rig.paths().logs.c_str());
  Say(what);
  CAMRIG_RETURN_IF_ERROR(rig.Start());
  CAMRIG_RETURN_IF_ERROR(rig.WaitUntilReady());
  Say("all nodes ready");
  std::cout << FormatStatusTable(QueryRigStatus(rig.rig()));

  for (const ArmResult& armed : ArmRig(rig.rig(), options.session)) {
    if (!armed.ok) return Error(Errc::kUnavailable, "arming " + armed.node.name + ": " + armed.message);
  }
  Say("session " + options.session + " armed on every node");

  CAMRIG_ASSIGN_OR_RETURN(const PulsePlan plan,
                          MakePulsePlan(options.triggers, options.rate_hz, options.width_ms));
  std::snprintf(what, sizeof what, "firing %d triggers at %.3g Hz (%.3g ms pulses)", options.triggers,
                options.rate_hz, options.width_ms);
  Say(what);
  CAMRIG_ASSIGN_OR_RETURN(const FireResult fired, FirePlan(rig.rig().output, plan, /*realtime=*/true, stop));
  std::cout << FormatFireResult(fired);
  if (fired.train.interrupted) return Error(Errc::kUnavailable, "interrupted");
  CAMRIG_ASSIGN_OR_RETURN(const bool saved, rig.WaitUntilSaved(options.triggers, 30 * kNanosPerSecond));
  if (!saved) Say("not every node reported all frames saved within 30 s; verifying what is there");
  Say("stopping the nodes");
  return OkStatus();
}

}  // namespace

int RunDemo(const DemoOptions& options, const std::atomic<bool>* stop) {
  LocalRigOptions rig_options;
  rig_options.out_dir = options.out_dir;
  rig_options.node_binary = options.node_binary;
  rig_options.width = options.width;
  rig_options.height = options.height;
  rig_options.frame_rate = options.frame_rate;
  rig_options.ready_timeout_s = options.ready_timeout_s;
  rig_options.log_level = options.verbose ? "debug" : "info";
  LocalRig rig(rig_options, stop);

  const Status ran = RunRig(options, stop, rig);
  rig.Stop(10 * kNanosPerSecond);
  const std::vector<std::string> node_failures = rig.NodeFailures();
  for (const std::string& failure : node_failures) std::cout << "camrig demo: " << failure;
  if (!ran.ok()) {
    std::cout << "camrig demo: FAILED: " << ran.error().message() << "\n";
    return 1;
  }

  VerifyOptions verify;
  for (const LocalCamera& camera : rig.cameras()) {
    verify.expected_cameras.push_back(camera.camera_id);
    verify.spool_dirs.push_back(rig.paths().Spool(camera.camera_id).string());
  }
  verify.expected_triggers = options.triggers;
  // Free-running sensors: a selected frame is within one frame duration of its edge, and the cameras'
  // frames for one trigger within one frame duration of each other. The synthetic sensors render on
  // this machine's CPU and skip a frame when it is busy, so allow two.
  const double frame_us = 1e6 / options.frame_rate;
  verify.tolerances.max_edge_to_frame_ms = 2.0 * frame_us / 1e3;
  verify.tolerances.max_sensor_spread_us = 2.0 * frame_us;
  verify.tolerances.max_edge_spread_us = 2000.0;  // one machine, one clock: bus delivery jitter only
  const std::string session_dir = (rig.paths().storage / options.session).string();
  Expected<VerifyReport> report = VerifySession(session_dir, verify);
  if (!report.ok()) {
    std::cout << "camrig demo: FAILED: " << report.error().message() << "\n";
    return 1;
  }
  std::cout << "\nframes: " << session_dir << "/{";
  for (std::size_t i = 0; i < report->cameras.size(); ++i) {
    std::cout << (i > 0 ? "," : "") << report->cameras[i].camera_id;
  }
  std::cout << "}/\n\n" << FormatVerifyReport(*report);
  std::cout << "\nverify again with: camrig verify " << session_dir << "\n";
  return report->ok() && node_failures.empty() ? 0 : 1;
}

}  // namespace camrig
