// /metrics text checked by a well-kept parser (Debian's python3-prometheus-client) and by value.
#include "capture/node_metrics.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace camrig {
namespace {

TEST(NodeMetricsTest, HistogramBucketsAreCumulative) {
  LatencyHistogram h;
  h.Observe(50 * 1000);            // 50 us
  h.Observe(3 * kNanosPerMilli);   // 3 ms
  h.Observe(2 * kNanosPerSecond);  // beyond the last bound
  EXPECT_EQ(h.count(), 3u);
  EXPECT_EQ(h.cumulative(0), 1u);  // <= 100 us
  EXPECT_EQ(h.cumulative(5), 2u);  // <= 5 ms
  EXPECT_EQ(h.cumulative(LatencyHistogram::kBoundsSeconds.size() - 1), 2u);
  EXPECT_NEAR(h.sum_seconds(), 2.00305, 1e-9);
  EXPECT_NEAR(h.max_seconds(), 2.0, 1e-12);
}

TEST(NodeMetricsTest, PrometheusClientParserAcceptsTheText) {
  const char* python = "/usr/bin/python3";
  if (std::system((std::string(python) + " -c 'import prometheus_client' 2>/dev/null").c_str()) != 0) {
    GTEST_SKIP() << "python3-prometheus-client not installed (scripts/install-deps.sh installs it)";
  }
  LatencyHistogram h;
  for (int i = 0; i < 10; ++i) h.Observe(i * 100 * 1000);
  NodeMetrics m;
  m.camera_id = "cam0";
  m.session = "slope-01";
  m.counters.triggers = 12;
  m.counters.saved = 11;
  m.storage_free_bytes = 1.5e9;
  m.edge_latency = &h;
  const std::string dir = ::testing::TempDir() + "/camrig-metrics-" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/metrics.txt") << RenderPrometheus(m);
  // Parses every family and prints name/sample values, which we check below.
  const std::string script =
      "import sys\n"
      "from prometheus_client.parser import text_string_to_metric_families\n"
      "for f in text_string_to_metric_families(open(sys.argv[1]).read()):\n"
      "  for s in f.samples:\n"
      "    print(f.type, s.name, s.labels.get('le', ''), s.value)\n";
  std::ofstream(dir + "/parse.py") << script;
  const std::string cmd = std::string(python) + " " + dir + "/parse.py " + dir + "/metrics.txt 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, pipe)) out += buf;
  const int rc = ::pclose(pipe);
  std::filesystem::remove_all(dir);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("counter camrig_triggers_total  12.0"), std::string::npos) << out;
  EXPECT_NE(out.find("gauge camrig_storage_free_bytes  1500000000.0"), std::string::npos) << out;
  EXPECT_NE(out.find("histogram camrig_edge_handling_latency_seconds_bucket 0.0005 6.0"), std::string::npos)
      << out;  // 0, 100, .., 500 us
  EXPECT_NE(out.find("histogram camrig_edge_handling_latency_seconds_count  10.0"), std::string::npos) << out;
}

}  // namespace
}  // namespace camrig
