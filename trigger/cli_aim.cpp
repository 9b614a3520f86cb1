// Aiming and focusing from the control computer: `camrig preview` (every camera's preview and one
// contact sheet), `camrig snap` (one lossless test frame per camera, outside any session) and
// `camrig focus [--watch]` (the focus figure of every camera, refreshed while the lenses are turned).
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <future>
#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "common/atomic_file.h"
#include "trigger/cli.h"
#include "trigger/contact_sheet.h"
#include "trigger/node_client.h"
#include "trigger/stop_signal.h"

namespace camrig::trigger {
namespace {

namespace fs = std::filesystem;

struct AimFlags {
  std::string rig = DefaultRigPath();
  std::string out;
  int width = 480;
  bool watch = false;
  double interval_s = 1.0;
};

Expected<RigConfig> Rig(const AimFlags& flags, const char* command) {
  Expected<RigConfig> rig = LoadRigConfig(flags.rig);
  if (!rig.ok()) std::cerr << "camrig " << command << ": " << rig.error().message() << "\n";
  return rig;
}

int RunPreview(const AimFlags& flags) {
  Expected<RigConfig> rig = Rig(flags, "preview");
  if (!rig.ok()) return 2;
  if (const Status made = MakeDirectories(flags.out); !made.ok()) {
    std::cerr << "camrig preview: " << made.error().message() << "\n";
    return 2;
  }
  const std::vector<CameraPreview> previews = FetchPreviews(*rig, flags.width);
  int missing = 0;
  for (const CameraPreview& p : previews) {
    if (p.image.empty()) {
      std::cout << p.node.camera_id << ": NO PREVIEW: " << p.error << "\n";
      ++missing;
      continue;
    }
    const std::string path = (fs::path(flags.out) / (p.node.camera_id + ".png")).string();
    cv::imwrite(path, p.image);
    char focus[32];
    std::snprintf(focus, sizeof focus, "%.1f", p.focus);
    std::cout << p.node.camera_id << ": " << path << " (" << p.image.cols << "x" << p.image.rows << ", focus "
              << (p.focus >= 0 ? focus : "-") << ")\n";
  }
  const std::string sheet = (fs::path(flags.out) / "contact-sheet.png").string();
  if (!cv::imwrite(sheet, MakeContactSheet(previews, flags.width))) {
    std::cerr << "camrig preview: cannot write " << sheet << "\n";
    return 1;
  }
  std::cout << "contact sheet: " << sheet << "\n";
  return missing > 0 ? 1 : 0;
}

int RunSnap(const AimFlags& flags) {
  Expected<RigConfig> rig = Rig(flags, "snap");
  if (!rig.ok()) return 2;
  if (const Status made = MakeDirectories(flags.out); !made.ok()) {
    std::cerr << "camrig snap: " << made.error().message() << "\n";
    return 2;
  }
  std::vector<std::future<Expected<std::string>>> pending;
  for (const RigNode& node : rig->nodes) {
    pending.push_back(std::async(std::launch::async, GetNodeBytes, node.control, std::string("/snapshot.png"),
                                 4 * rig->http_timeout_ms));
  }
  int failed = 0;
  for (std::size_t i = 0; i < rig->nodes.size(); ++i) {
    Expected<std::string> png = pending[i].get();
    const RigNode& node = rig->nodes[i];
    if (!png.ok()) {
      std::cout << node.camera_id << ": FAILED: " << png.error().message() << "\n";
      ++failed;
      continue;
    }
    const std::string path = (fs::path(flags.out) / (node.camera_id + ".png")).string();
    if (const Status written = WriteFileAtomic(path, *png); !written.ok()) {
      std::cout << node.camera_id << ": FAILED: " << written.error().message() << "\n";
      ++failed;
      continue;
    }
    std::cout << node.camera_id << ": " << path << " (" << png->size() << " bytes)\n";
  }
  return failed > 0 ? 1 : 0;
}

int RunFocus(const AimFlags& flags) {
  Expected<RigConfig> rig = Rig(flags, "focus");
  if (!rig.ok()) return 2;
  const std::atomic<bool>* stop = InstallStopHandlers();
  const bool tty = ::isatty(STDOUT_FILENO) != 0;
  std::vector<double> best(rig->nodes.size(), -1);
  int failed = 0;
  for (int round = 0; !stop->load(); ++round) {
    std::vector<std::future<Expected<NodeReply>>> pending;
    for (const RigNode& node : rig->nodes) {
      pending.push_back(std::async(std::launch::async, GetJson, node.control, std::string("/focus"),
                                   2 * rig->http_timeout_ms));
    }
    if (tty && round > 0) std::cout << "\033[" << rig->nodes.size() << "A";  // redraw the block in place
    failed = 0;
    for (std::size_t i = 0; i < rig->nodes.size(); ++i) {
      Expected<NodeReply> reply = pending[i].get();
      char line[160];
      if (reply.ok() && reply->http_status == 200 && reply->body.contains("focus") &&
          reply->body["focus"].is_number()) {
        const double focus = reply->body["focus"].get<double>();
        best[i] = std::max(best[i], focus);
        std::snprintf(line, sizeof line, "%-8s focus %10.1f   best %10.1f   %s",
                      rig->nodes[i].camera_id.c_str(), focus, best[i],
                      focus >= best[i] ? "<- sharpest so far" : "");
      } else {
        ++failed;
        std::snprintf(line, sizeof line, "%-8s no focus figure: %.120s", rig->nodes[i].camera_id.c_str(),
                      reply.ok() ? ("HTTP " + std::to_string(reply->http_status)).c_str()
                                 : reply.error().message().c_str());
      }
      std::cout << line << (tty ? "\033[K\n" : "\n");
    }
    std::cout << std::flush;
    if (!flags.watch) break;
    SleepUntil(MonotonicNow() + static_cast<Nanos>(flags.interval_s * 1e9));
  }
  return failed > 0 ? 1 : 0;
}

void AddRig(CLI::App* command, AimFlags& flags) {
  command->add_option("--rig", flags.rig, "Rig config ($CAMRIG_RIG, else /etc/camrig/rig.yaml)")
      ->capture_default_str();
}

}  // namespace

void AddAimCommands(CLI::App& app, int& exit_code) {
  auto preview = std::make_shared<AimFlags>();
  CLI::App* p = app.add_subcommand(
      "preview",
      "Every camera's preview into --out DIR, and one contact sheet (camera id, focus, histogram)");
  AddRig(p, *preview);
  p->add_option("--out", preview->out, "Folder for CAM.png and contact-sheet.png")->required();
  p->add_option("--width", preview->width, "Preview width per camera")
      ->check(CLI::Range(64, 1920))
      ->capture_default_str();
  p->callback([preview, &exit_code] { exit_code = RunPreview(*preview); });

  auto snap = std::make_shared<AimFlags>();
  CLI::App* s = app.add_subcommand(
      "snap",
      "One lossless test frame from every camera (up to 1920 px wide) into --out DIR, outside any session");
  AddRig(s, *snap);
  s->add_option("--out", snap->out, "Scratch folder for CAM.png")->required();
  s->callback([snap, &exit_code] { exit_code = RunSnap(*snap); });

  auto focus = std::make_shared<AimFlags>();
  CLI::App* f = app.add_subcommand(
      "focus",
      "Every camera's focus figure (variance of the Laplacian; larger is sharper, per camera and scene)");
  AddRig(f, *focus);
  f->add_flag("--watch", focus->watch, "Refresh until Ctrl-C, while turning the lenses");
  f->add_option("--interval-s", focus->interval_s, "Refresh period with --watch")
      ->check(CLI::Range(0.2, 60.0))
      ->capture_default_str();
  f->callback([focus, &exit_code] { exit_code = RunFocus(*focus); });
}

}  // namespace camrig::trigger
