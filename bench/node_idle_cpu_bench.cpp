// bench_node_idle_cpu: CPU a camrig-node uses while it waits for triggers. It must block in poll(), not
// spin: its main (poll-loop) thread should wake about once per camera frame and use next to no CPU.
// The synthetic camera renders every frame on the node's own CPU (on a Pi the ISP does that work), so
// the table splits the CPU by thread, from /proc/PID/task/TID/{stat,status}.
//
// Usage: bench_node_idle_cpu [--seconds 10] [--frame-rate 10] [--width 820 --height 616] [--node-binary PATH]
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

// CLI11's inlined string splitting trips GCC 12's -Wnull-dereference (a false positive in its code).
#include "common/atomic_file.h"
#include "common/cli.h"
#include "trigger/local_rig.h"

namespace camrig {
namespace {
namespace fs = std::filesystem;

struct ThreadSample {
  std::string name;
  double cpu_s = 0;  // utime + stime
  long long voluntary_switches = 0;
  long long involuntary_switches = 0;
};

// /proc/PID/task/TID/stat: "tid (comm) state ... utime(14) stime(15) ...".
std::map<int, ThreadSample> SampleThreads(pid_t pid) {
  std::map<int, ThreadSample> threads;
  const double ticks = static_cast<double>(sysconf(_SC_CLK_TCK));
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
    const int tid = std::stoi(entry.path().filename().string());
    Expected<std::string> stat = ReadFileToString((entry.path() / "stat").string());
    if (!stat.ok()) continue;
    const auto open = stat->find('(');
    const auto close = stat->rfind(')');
    if (open == std::string::npos || close == std::string::npos) continue;
    ThreadSample sample;
    sample.name = stat->substr(open + 1, close - open - 1);
    std::istringstream rest(stat->substr(close + 2));
    std::vector<std::string> fields;
    for (std::string f; rest >> f;) fields.push_back(f);
    // fields[0] is field 3 (state): utime is field 14 -> index 11, stime 15 -> 12.
    if (fields.size() < 13) continue;
    sample.cpu_s = (std::stod(fields[11]) + std::stod(fields[12])) / ticks;
    std::ifstream status(entry.path() / "status");
    for (std::string line; std::getline(status, line);) {
      if (line.rfind("voluntary_ctxt_switches:", 0) == 0)
        sample.voluntary_switches = std::stoll(line.substr(24));
      if (line.rfind("nonvoluntary_ctxt_switches:", 0) == 0) {
        sample.involuntary_switches = std::stoll(line.substr(27));
      }
    }
    threads[tid] = sample;
  }
  return threads;
}

int Main(int argc, char** argv) {
  CLI::App app{"bench_node_idle_cpu: a node's CPU use while it waits for triggers"};
  double seconds = 10;
  LocalRigOptions options;
  options.rows = 1;
  options.cols = 1;
  options.out_dir = (fs::temp_directory_path() / ("camrig-bench-idle-" + std::to_string(getpid()))).string();
  app.add_option("--seconds", seconds, "Measurement window")->check(CLI::Range(1.0, 600.0));
  app.add_option("--frame-rate", options.frame_rate, "Synthetic camera frame rate")
      ->check(CLI::Range(1.0, 60.0));
  app.add_option("--width", options.width, "Image width")->check(CLI::Range(64, 3280));
  app.add_option("--height", options.height, "Image height")->check(CLI::Range(48, 2464));
  app.add_option("--node-binary", options.node_binary, "camrig-node (default: beside this build tree)");
  CLI11_PARSE(app, argc, argv);

  const std::string out = options.out_dir;
  int rc = 0;
  {
    LocalRig rig(options, nullptr);
    Status s = rig.Prepare();
    if (s.ok()) s = rig.Start();
    if (s.ok()) s = rig.WaitUntilReady();
    if (!s.ok()) {
      std::fprintf(stderr, "bench_node_idle_cpu: %s\n", s.error().message().c_str());
      return 1;
    }
    const pid_t pid = rig.nodes().front().pid;
    SleepUntil(MonotonicNow() + kNanosPerSecond);  // past start-up
    const auto before = SampleThreads(pid);
    const Nanos t0 = MonotonicNow();
    SleepUntil(t0 + static_cast<Nanos>(seconds * 1e9));
    const auto after = SampleThreads(pid);
    const double elapsed = (MonotonicNow() - t0) / 1e9;

    std::printf("camrig-node idle for %.1f s: %dx%d synthetic camera at %.1f fps, no triggers\n\n", elapsed,
                options.width, options.height, options.frame_rate);
    std::printf("| %-6s | %-16s | %8s | %12s | %14s |\n", "tid", "thread", "CPU %", "wakeups/s",
                "preempted/s");
    std::printf("|--------|------------------|----------|--------------|----------------|\n");
    double total = 0;
    for (const auto& [tid, a] : after) {
      const auto it = before.find(tid);
      const ThreadSample b = it == before.end() ? ThreadSample{} : it->second;
      const double cpu = 100.0 * (a.cpu_s - b.cpu_s) / elapsed;
      total += cpu;
      std::printf("| %6d | %-16s | %8.2f | %12.1f | %14.1f |%s\n", tid, a.name.c_str(), cpu,
                  (a.voluntary_switches - b.voluntary_switches) / elapsed,
                  (a.involuntary_switches - b.involuntary_switches) / elapsed,
                  tid == pid ? "  <- poll loop" : "");
    }
    std::printf("| %-6s | %-16s | %8.2f | %12s | %14s |\n", "all", "", total, "", "");
    rig.Stop(10 * kNanosPerSecond);
    for (const std::string& failure : rig.NodeFailures()) {
      std::printf("%s", failure.c_str());
      rc = 1;
    }
  }
  std::error_code ec;
  fs::remove_all(out, ec);
  return rc;
}

}  // namespace
}  // namespace camrig

int main(int argc, char** argv) {
  return camrig::Main(argc, argv);
}
