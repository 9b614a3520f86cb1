#include "capture/control_server.h"

#include <httplib.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>

#include <cerrno>
#include <nlohmann/json.hpp>

namespace camrig {
namespace {

// The loop answers within one poll iteration; this only guards against a wedged loop.
constexpr auto kReplyTimeout = std::chrono::seconds(5);

std::string ErrorBody(const std::string& message) {
  return nlohmann::json{{"error", message}}.dump();
}

}  // namespace

ControlServer::ControlServer() = default;

ControlServer::~ControlServer() {
  Stop();
}

Status ControlServer::Start(const std::string& address, int port) {
  request_fd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!request_fd_.valid()) return SystemError("eventfd for control requests", errno);
  server_ = std::make_unique<httplib::Server>();
  const auto reply = [](httplib::Response& res, const ControlReply& r) {
    res.status = r.http_status;
    res.set_content(r.body, "application/json");
  };
  server_->Get("/status", [this, reply](const httplib::Request&, httplib::Response& res) {
    reply(res, Post(ControlRequest::Kind::kStatus, ""));
  });
  server_->Post("/session", [this, reply](const httplib::Request& req, httplib::Response& res) {
    reply(res, Post(ControlRequest::Kind::kArmSession, req.body));
  });
  if (port == 0) {
    port_ = server_->bind_to_any_port(address);
    if (port_ < 0) return Error(Errc::kUnavailable, "control: cannot bind " + address + ":0");
  } else {
    if (!server_->bind_to_port(address, port)) {
      return Error(Errc::kUnavailable, "control: cannot listen on " + address + ":" + std::to_string(port) +
                                           " (address in use or not local?)");
    }
    port_ = port;
  }
  thread_ = std::thread([this] { server_->listen_after_bind(); });
  return OkStatus();
}

ControlReply ControlServer::Post(ControlRequest::Kind kind, std::string body) {
  std::future<ControlReply> future;
  {
    std::lock_guard lock(mutex_);
    if (stopped_) return {503, ErrorBody("node is stopping")};
    ControlRequest request;
    request.kind = kind;
    request.body = std::move(body);
    future = request.reply.get_future();
    queue_.push_back(std::move(request));
  }
  const std::uint64_t one = 1;
  while (::write(request_fd_.get(), &one, sizeof(one)) < 0 && errno == EINTR) {
  }
  if (future.wait_for(kReplyTimeout) != std::future_status::ready) {
    return {503, ErrorBody("node did not answer in time")};
  }
  try {
    return future.get();
  } catch (const std::future_error&) {
    return {503, ErrorBody("node is stopping")};
  }
}

void ControlServer::TakeRequests(std::vector<ControlRequest>* out) {
  std::uint64_t count = 0;
  while (::read(request_fd_.get(), &count, sizeof(count)) < 0 && errno == EINTR) {
  }
  std::lock_guard lock(mutex_);
  while (!queue_.empty()) {
    out->push_back(std::move(queue_.front()));
    queue_.pop_front();
  }
}

void ControlServer::Stop() {
  {
    std::lock_guard lock(mutex_);
    if (stopped_) return;
    stopped_ = true;
    for (auto& request : queue_) request.reply.set_value({503, ErrorBody("node is stopping")});
    queue_.clear();
  }
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
}

}  // namespace camrig
