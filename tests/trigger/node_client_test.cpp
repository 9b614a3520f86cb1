// camrig status / arm against small in-process HTTP servers that answer like nodes (docs/contracts.md).
#include "trigger/node_client.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <mutex>
#include <thread>

namespace camrig {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;

// A fake node: GET /status answers `status`; POST /session records the body and answers like a node.
class FakeNode {
 public:
  explicit FakeNode(json status) : status_(std::move(status)) {
    server_.Get("/status", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(status_.dump(), "application/json");
    });
    server_.Post("/session", [this](const httplib::Request& req, httplib::Response& res) {
      std::lock_guard<std::mutex> lock(mutex_);
      bodies_.push_back(req.body);
      const json body = json::parse(req.body, nullptr, false);
      if (!body.is_object() || !body.contains("session") || body["session"] == "bad name") {
        res.status = 400;
        res.set_content(json{{"error", "bad session name"}}.dump(), "application/json");
        return;
      }
      json reply = status_;
      reply["session"] = body["session"];
      reply["state"] = "capturing";
      res.set_content(reply.dump(), "application/json");
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~FakeNode() {
    server_.stop();
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  std::vector<std::string> bodies() {
    std::lock_guard<std::mutex> lock(mutex_);
    return bodies_;
  }

 private:
  json status_;
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mutex_;
  std::vector<std::string> bodies_;
};

json NodeStatus(const std::string& camera, bool marker) {
  return {{"camera_id", camera},
          {"host", "h-" + camera},
          {"state", "idle"},
          {"session", "unarmed-20261215"},
          {"mode", "still"},
          {"storage", {{"path", "/mnt/camrig"}, {"marker_present", marker}, {"writable", marker}}},
          {"spool", {{"files", 0}, {"bytes", 0}, {"limit_bytes", 1 << 30}}},
          {"counters", {{"triggers", 3}, {"saved", 3}, {"dropped", 0}}},
          {"queue_depth", 0},
          {"trigger_level", false},
          {"camera", {{"description", "synthetic 820x616"}, {"frames", 100}, {"frame_rate", 10.0}}},
          {"uptime_s", 12},
          {"version", "0.1.0"}};
}

// A port nobody listens on: bind a socket to an ephemeral port, read it, close it.
int DeadPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  EXPECT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  socklen_t len = sizeof addr;
  EXPECT_EQ(getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len), 0);
  close(fd);
  return ntohs(addr.sin_port);
}

RigConfig Rig(const std::vector<std::pair<std::string, std::string>>& nodes) {
  RigConfig rig;
  for (const auto& [camera, url] : nodes) rig.nodes.push_back({"node-" + camera, camera, url});
  rig.http_timeout_ms = 500;
  return rig;
}

TEST(NodeStatus, TableMarksDownAndMarkerlessNodes) {
  FakeNode good(NodeStatus("cam0", true));
  FakeNode no_marker(NodeStatus("cam1", false));
  const std::string dead = "http://127.0.0.1:" + std::to_string(DeadPort());
  const RigConfig rig = Rig({{"cam0", good.url()}, {"cam1", no_marker.url()}, {"cam2", dead}});
  const std::vector<NodeStatusRow> rows = QueryRigStatus(rig);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_TRUE(rows[0].reachable);
  EXPECT_TRUE(rows[0].healthy());
  EXPECT_TRUE(rows[1].reachable);
  EXPECT_FALSE(rows[1].healthy());
  EXPECT_FALSE(rows[2].reachable);
  EXPECT_FALSE(rows[2].healthy());
  const std::string table = FormatStatusTable(rows);
  EXPECT_THAT(table, HasSubstr("node-cam2"));
  EXPECT_THAT(table, HasSubstr("DOWN"));
  EXPECT_THAT(table, HasSubstr("MISSING"));
  EXPECT_THAT(table, HasSubstr("connection refused"));
  // Fixed width: no line wider than 79 columns, however long the reasons.
  std::size_t start = 0;
  while (start < table.size()) {
    const std::size_t end = table.find('\n', start);
    EXPECT_LE(end - start, 79u) << table.substr(start, end - start);
    start = end + 1;
  }
}

TEST(NodeStatus, BudgetWarningsAreShownUnderTheirNode) {
  json status = NodeStatus("cam0", true);
  status["budget"] = {
      {"warnings", {"a 5-frame burst at 30 fps needs 5 s of writing; at most 2.1 triggers/s fit"}}};
  FakeNode node(status);
  const std::string table = FormatStatusTable(QueryRigStatus(Rig({{"cam0", node.url()}})));
  EXPECT_THAT(table, HasSubstr("budget: a 5-frame burst"));
}

TEST(NodeStatus, CameraIdMismatchIsWarned) {
  FakeNode node(NodeStatus("cam7", true));
  const std::string table = FormatStatusTable(QueryRigStatus(Rig({{"cam0", node.url()}})));
  EXPECT_THAT(table, HasSubstr("reports camera_id cam7"));
}

TEST(NodeArm, PostsTheSessionToEveryNode) {
  FakeNode a(NodeStatus("cam0", true));
  FakeNode b(NodeStatus("cam1", true));
  const std::string dead = "http://127.0.0.1:" + std::to_string(DeadPort());
  const std::vector<ArmResult> results =
      ArmRig(Rig({{"cam0", a.url()}, {"cam1", b.url()}, {"cam2", dead}}), "slope-01");
  ASSERT_EQ(results.size(), 3u);
  EXPECT_TRUE(results[0].ok) << results[0].message;
  EXPECT_TRUE(results[1].ok) << results[1].message;
  EXPECT_FALSE(results[2].ok);
  ASSERT_EQ(a.bodies().size(), 1u);
  EXPECT_EQ(json::parse(a.bodies()[0])["session"], "slope-01");
  EXPECT_THAT(results[0].message, HasSubstr("capturing"));
}

TEST(NodeArm, RefusalIsReportedWithTheNodesReason) {
  FakeNode a(NodeStatus("cam0", true));
  const std::vector<ArmResult> results = ArmRig(Rig({{"cam0", a.url()}}), "bad name");
  ASSERT_EQ(results.size(), 1u);
  EXPECT_FALSE(results[0].ok);
  EXPECT_THAT(results[0].message, HasSubstr("HTTP 400"));
  EXPECT_THAT(results[0].message, HasSubstr("bad session name"));
}

TEST(NodeClient, DownReasonsSayWhatToCheck) {
  Expected<NodeReply> refused = GetNodeStatus("http://127.0.0.1:" + std::to_string(DeadPort()), 500);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.error().message(), HasSubstr("connection refused"));
  Expected<NodeReply> dns = GetNodeStatus("http://no-such-node.invalid:8470", 500);
  ASSERT_FALSE(dns.ok());
  EXPECT_THAT(dns.error().message(), HasSubstr("DNS"));
}

TEST(NodeClient, UnusableUrlIsAnError) {
  Expected<NodeReply> reply = GetNodeStatus("ftp://example", 100);
  EXPECT_FALSE(reply.ok());
}

}  // namespace
}  // namespace camrig
