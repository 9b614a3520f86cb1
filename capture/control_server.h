// The node's HTTP control API (docs/contracts.md: GET /status, POST /session) on cpp-httplib.
// The HTTP thread never touches daemon state: each request is queued for the poll loop (which is
// woken through an eventfd) and the HTTP thread waits for the loop's reply.
#pragma once

#include <chrono>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/status.h"
#include "common/unique_fd.h"

namespace httplib {
class Server;
}

namespace camrig {

struct ControlReply {
  int http_status = 200;
  std::string body;  // JSON
};

struct ControlRequest {
  enum class Kind { kStatus, kArmSession };
  Kind kind = Kind::kStatus;
  std::string body;  // request body (POST /session)
  std::promise<ControlReply> reply;
};

class ControlServer {
 public:
  ControlServer();
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Binds address:port (port 0 = any free port) and starts serving on its own thread.
  Status Start(const std::string& address, int port);
  int port() const { return port_; }

  // Readable when requests wait for the loop.
  int request_fd() const { return request_fd_.get(); }
  void TakeRequests(std::vector<ControlRequest>* out);

  // Stops serving; requests still queued are answered 503.
  void Stop();

 private:
  ControlReply Post(ControlRequest::Kind kind, std::string body);

  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  int port_ = -1;
  UniqueFd request_fd_;
  std::mutex mutex_;
  std::deque<ControlRequest> queue_;
  bool stopped_ = false;
};

}  // namespace camrig
