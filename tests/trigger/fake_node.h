// A stand-in for camrig-node's control API in tests (docs/contracts.md "Node control API"): answers
// GET /status with a status document the test can change, and POST /session, /session/stop as a node
// does (arming changes the session it reports). Binds 127.0.0.1 on a free port.
#pragma once

#include <httplib.h>

#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

namespace camrig::testing_support {

inline nlohmann::json FakeNodeStatus(const std::string& camera,
                                     const std::string& session = "unarmed-20261217") {
  return {{"camera_id", camera},
          {"host", "h-" + camera},
          {"state", "idle"},
          {"ready", true},
          {"session", session},
          {"mode", "still"},
          {"storage", {{"path", "/mnt/camrig"}, {"marker_present", true}, {"writable", true}}},
          {"spool", {{"files", 0}, {"bytes", 0}, {"limit_bytes", 1 << 30}}},
          {"counters", {{"triggers", 0}, {"saved", 0}, {"dropped", 0}}},
          {"queue_depth", 0},
          {"timing", {{"exposure_known", true}}},
          {"sync", {{"mode", "free"}}},
          {"camera", {{"description", "fake " + camera}, {"frames", 100}, {"frame_rate", 10.0}}},
          {"budget", {{"warnings", nlohmann::json::array()}}},
          {"version", "test"}};
}

class FakeNode {
 public:
  explicit FakeNode(nlohmann::json status) : status_(std::move(status)) {
    server_.Get("/status", [this](const httplib::Request&, httplib::Response& res) {
      std::lock_guard lock(mutex_);
      res.set_content(status_.dump(), "application/json");
    });
    server_.Post("/session", [this](const httplib::Request& req, httplib::Response& res) {
      const nlohmann::json body = nlohmann::json::parse(req.body, nullptr, false);
      std::lock_guard lock(mutex_);
      ++changes_;
      status_["session"] = body.is_object() ? body.value("session", "?") : "?";
      res.set_content(status_.dump(), "application/json");
    });
    server_.Post("/session/stop", [this](const httplib::Request&, httplib::Response& res) {
      std::lock_guard lock(mutex_);
      ++changes_;
      status_["session"] = "unarmed-20261217";
      res.set_content(status_.dump(), "application/json");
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
  void Set(const std::string& pointer, nlohmann::json value) {
    std::lock_guard lock(mutex_);
    status_[nlohmann::json::json_pointer(pointer)] = std::move(value);
  }
  int changes() {
    std::lock_guard lock(mutex_);
    return changes_;
  }

 private:
  nlohmann::json status_;
  int changes_ = 0;
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mutex_;
};

}  // namespace camrig::testing_support
