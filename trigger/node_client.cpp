#include "trigger/node_client.h"

#include <httplib.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <future>
#include <sstream>

namespace camrig {
namespace {

using nlohmann::json;

void SetTimeouts(httplib::Client& client, int timeout_ms) {
  const time_t sec = timeout_ms / 1000;
  const time_t usec = static_cast<time_t>(timeout_ms % 1000) * 1000;
  client.set_connection_timeout(sec, usec);
  client.set_read_timeout(sec, usec);
  client.set_write_timeout(sec, usec);
}

// What connect() says for host:port within the timeout: "connection refused", "no route to host", ...
// cpp-httplib reports every failure to connect as one Error::Connection, so the CLI asks once more
// itself to name the real reason.
std::string ProbeConnect(const std::string& host, const std::string& port, int timeout_ms) {
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (::getaddrinfo(host.c_str(), port.c_str(), &hints, &found) != 0 || found == nullptr) return "DNS";
  const int fd = ::socket(found->ai_family, found->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  int error = 0;
  if (fd < 0) {
    error = errno;
  } else if (::connect(fd, found->ai_addr, found->ai_addrlen) != 0) {
    error = errno;
    if (error == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      if (::poll(&p, 1, timeout_ms) <= 0) {
        error = ETIMEDOUT;
      } else {
        socklen_t size = sizeof error;
        ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &size);
      }
    }
  }
  if (fd >= 0) ::close(fd);
  ::freeaddrinfo(found);
  return error == 0 ? "connected" : std::strerror(error);
}

// Why a connection failed, in the operator's words, with what to check.
std::string DescribeFailure(const std::string& base_url, httplib::Error error, int timeout_ms) {
  std::string host =
      base_url.substr(base_url.find("://") == std::string::npos ? 0 : base_url.find("://") + 3);
  std::string port = "80";
  if (const auto colon = host.rfind(':'); colon != std::string::npos) {
    port = host.substr(colon + 1);
    host = host.substr(0, colon);
  }
  if (error == httplib::Error::Connection || error == httplib::Error::ConnectionTimeout) {
    const std::string probe = ProbeConnect(host, port, timeout_ms);
    if (probe == "DNS")
      return "DNS: cannot resolve " + host + " (check the name in the rig file, /etc/hosts)";
    if (probe == std::strerror(ECONNREFUSED)) {
      return "connection refused: nothing listens on " + host + ":" + port +
             " (is the service running there? systemctl status camrig-node; port right?)";
    }
    if (probe == std::strerror(ETIMEDOUT)) {
      return "timeout connecting to " + host + ":" + port + " (host down, cable, or firewall?)";
    }
    if (probe == "connected") return "connection failed, but the port answers now (service restarting?)";
    return probe + " (" + host + ":" + port + ": host down, cable, or routing?)";
  }
  if (error == httplib::Error::Read)
    return "no reply in time (overloaded or hung? journalctl -u camrig-node)";
  return httplib::to_string(error);
}

Expected<NodeReply> ToReply(const std::string& what, const std::string& base_url,
                            const httplib::Result& result, int timeout_ms) {
  if (!result)
    return Error(Errc::kUnavailable, what + ": " + DescribeFailure(base_url, result.error(), timeout_ms));
  NodeReply reply;
  reply.http_status = result->status;
  try {
    reply.body = json::parse(result->body);
  } catch (const json::exception&) {
    // Error replies may be plain text; keep it for the message.
    if (result->status == 200) return Error(Errc::kParse, what + ": reply is not JSON");
    reply.body = json{{"error", result->body}};
  }
  return reply;
}

template <typename Fn>
Expected<NodeReply> WithClient(const std::string& base_url, int timeout_ms, const std::string& what,
                               Fn&& fn) {
  try {
    httplib::Client client(base_url);
    if (!client.is_valid()) return Error(Errc::kInvalidArgument, what + ": unusable URL");
    SetTimeouts(client, timeout_ms);
    return ToReply(what, base_url, fn(client), timeout_ms);
  } catch (const std::exception& e) {
    return Error(Errc::kInvalidArgument, what + ": " + e.what());
  }
}

std::string JsonString(const json& doc, const json::json_pointer& pointer,
                       const std::string& fallback = "-") {
  if (!doc.contains(pointer)) return fallback;
  const json& value = doc.at(pointer);
  if (value.is_string()) return value.get<std::string>();
  if (value.is_null()) return fallback;
  return value.dump();
}

bool JsonTrue(const json& doc, const json::json_pointer& pointer) {
  return doc.contains(pointer) && doc.at(pointer).is_boolean() && doc.at(pointer).get<bool>();
}

}  // namespace

Expected<NodeReply> GetNodeStatus(const std::string& base_url, int timeout_ms) {
  return WithClient(base_url, timeout_ms, "GET " + base_url + "/status",
                    [](httplib::Client& client) { return client.Get("/status"); });
}

Expected<NodeReply> GetJson(const std::string& base_url, const std::string& path, int timeout_ms) {
  return WithClient(base_url, timeout_ms, "GET " + base_url + path,
                    [&](httplib::Client& client) { return client.Get(path.c_str()); });
}

Expected<NodeReply> PostJson(const std::string& base_url, const std::string& path, const json& body,
                             const std::string& token, int timeout_ms) {
  const std::string text = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return WithClient(base_url, timeout_ms, "POST " + base_url + path, [&](httplib::Client& client) {
    if (!token.empty()) client.set_bearer_token_auth(token.c_str());
    return client.Post(path.c_str(), text, "application/json");
  });
}

Expected<std::string> GetNodeBytes(const std::string& base_url, const std::string& path, int timeout_ms) {
  const std::string what = "GET " + base_url + path;
  try {
    httplib::Client client(base_url);
    if (!client.is_valid()) return Error(Errc::kInvalidArgument, what + ": unusable URL");
    SetTimeouts(client, timeout_ms);
    const httplib::Result result = client.Get(path.c_str());
    if (!result)
      return Error(Errc::kUnavailable, what + ": " + DescribeFailure(base_url, result.error(), timeout_ms));
    if (result->status != 200) {
      const json body = json::parse(result->body, nullptr, false);
      const std::string why = body.is_object() && body.contains("error") && body["error"].is_string()
                                  ? body["error"].get<std::string>()
                                  : std::string();
      return Error(Errc::kUnavailable,
                   what + ": HTTP " + std::to_string(result->status) + (why.empty() ? "" : ": " + why));
    }
    return result->body;
  } catch (const std::exception& e) {
    return Error(Errc::kInvalidArgument, what + ": " + e.what());
  }
}

Expected<NodeReply> PostNodeSession(const std::string& base_url, const std::string& session,
                                    const std::string& token, int timeout_ms) {
  const std::string body = json{{"session", session}}.dump(-1, ' ', false, json::error_handler_t::replace);
  return WithClient(base_url, timeout_ms, "POST " + base_url + "/session", [&](httplib::Client& client) {
    if (!token.empty()) client.set_bearer_token_auth(token.c_str());
    return client.Post("/session", body, "application/json");
  });
}

Expected<NodeReply> PostNodeStop(const std::string& base_url, const std::string& token, int timeout_ms) {
  return WithClient(base_url, timeout_ms, "POST " + base_url + "/session/stop", [&](httplib::Client& client) {
    if (!token.empty()) client.set_bearer_token_auth(token.c_str());
    return client.Post("/session/stop", "{}", "application/json");
  });
}

bool NodeStatusRow::healthy() const {
  return reachable && JsonTrue(status, json::json_pointer("/storage/marker_present")) &&
         JsonTrue(status, json::json_pointer("/storage/writable"));
}

std::vector<NodeStatusRow> QueryRigStatus(const RigConfig& rig) {
  // In parallel: a dead node costs one timeout, not one per node.
  std::vector<std::future<Expected<NodeReply>>> pending;
  for (const RigNode& node : rig.nodes) {
    pending.push_back(std::async(std::launch::async, GetNodeStatus, node.control, rig.http_timeout_ms));
  }
  std::vector<NodeStatusRow> rows;
  for (std::size_t i = 0; i < rig.nodes.size(); ++i) {
    NodeStatusRow row;
    row.node = rig.nodes[i];
    Expected<NodeReply> reply = pending[i].get();
    if (!reply.ok()) {
      row.error = reply.error().message();
    } else if (reply->http_status != 200) {
      row.error = "HTTP " + std::to_string(reply->http_status);
    } else {
      row.reachable = true;
      row.status = std::move(reply->body);
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

namespace {

// `text` cut to `width` columns ("~" marks the cut), so the table never wraps.
std::string Fit(const std::string& text, std::size_t width) {
  if (text.size() <= width) return text;
  return text.substr(0, width - 1) + "~";
}

// Lines of at most `width` characters, broken at spaces, each prefixed by `indent`.
void Wrapped(std::ostringstream& out, const std::string& indent, const std::string& text, std::size_t width) {
  std::string rest = text;
  while (!rest.empty()) {
    std::size_t cut = rest.size();
    if (cut > width) {
      cut = rest.rfind(' ', width);
      if (cut == std::string::npos || cut == 0) cut = width;
    }
    out << indent << rest.substr(0, cut) << "\n";
    rest = rest.substr(cut);
    while (!rest.empty() && rest.front() == ' ') rest.erase(0, 1);
  }
}

// The sync column: the node's phase-lock state, else its sync mode ("free"), else (older nodes)
// whether its frame stamps give exposure times (without them verify cannot claim sync).
std::string SyncState(const json& s) {
  using P = json::json_pointer;
  if (s.contains(P("/sync/state"))) return JsonString(s, P("/sync/state"));  // phase-lock: acquiring, locked
  if (s.contains(P("/sync/mode"))) return JsonString(s, P("/sync/mode"));    // free-running
  if (s.contains(P("/timing/exposure_known")))
    return JsonTrue(s, P("/timing/exposure_known")) ? "stamps" : "NO-EXP";
  return "-";
}

}  // namespace

std::string FormatStatusTable(const std::vector<NodeStatusRow>& rows) {
  // 79 columns: node camera state session storage sync triggers saved dropped spool.
  std::ostringstream out;
  char line[160];
  std::snprintf(line, sizeof line, "%-10s %-6s %-9s %-13s %-7s %-6s %5s %5s %4s %5s\n", "node", "camera",
                "state", "session", "storage", "sync", "trig", "saved", "drop", "spool");
  out << line;
  for (const NodeStatusRow& row : rows) {
    const std::string name = Fit(row.node.name, 10);
    if (!row.reachable) {
      std::snprintf(line, sizeof line, "%-10s %-6s %s\n", name.c_str(), Fit(row.node.camera_id, 6).c_str(),
                    "DOWN");
      out << line;
      Wrapped(out, "  ! ", row.error, 75);
      continue;
    }
    const json& s = row.status;
    using P = json::json_pointer;
    const std::string storage = !JsonTrue(s, P("/storage/marker_present")) ? "MISSING"
                                : !JsonTrue(s, P("/storage/writable"))     ? "RO"
                                                                           : "ok";
    const std::string dropped = JsonString(s, P("/counters/dropped"));
    std::string session = JsonString(s, P("/session"));
    if (session.rfind("unarmed-", 0) == 0) session = "(unarmed)";
    std::snprintf(line, sizeof line, "%-10s %-6s %-9s %-13s %-7s %-6s %5s %5s %4s %5s\n", name.c_str(),
                  Fit(JsonString(s, P("/camera_id")), 6).c_str(), Fit(JsonString(s, P("/state")), 9).c_str(),
                  Fit(session, 13).c_str(), storage.c_str(), Fit(SyncState(s), 6).c_str(),
                  Fit(JsonString(s, P("/counters/triggers")), 5).c_str(),
                  Fit(JsonString(s, P("/counters/saved")), 5).c_str(), Fit(dropped, 4).c_str(),
                  Fit(JsonString(s, P("/spool/files")), 5).c_str());
    out << line;
    if (storage != "ok") {
      const std::string problem = JsonString(s, P("/storage/problem"), "");
      Wrapped(out, "  ! ",
              "storage " + JsonString(s, P("/storage/path")) + ": " +
                  (problem.empty() ? (storage == "RO" ? "not writable" : "marker missing") : problem),
              75);
    }
    if (dropped != "0" && dropped != "-")
      Wrapped(out, "  ! ", dropped + " frame(s) dropped this session", 75);
    if (JsonString(s, P("/camera_id"), row.node.camera_id) != row.node.camera_id) {
      Wrapped(out, "  ! ",
              row.node.name + " reports camera_id " + JsonString(s, P("/camera_id")) +
                  ", the rig file says " + row.node.camera_id,
              75);
    }
    if (s.contains(P("/budget/warnings")) && s.at(P("/budget/warnings")).is_array()) {
      for (const json& warning : s.at(P("/budget/warnings"))) {
        if (warning.is_string()) Wrapped(out, "  budget: ", warning.get<std::string>(), 69);
      }
    }
  }
  return out.str();
}

namespace {

std::vector<ArmResult> ChangeRig(const RigConfig& rig, const std::string& session) {
  std::vector<ArmResult> results;
  Expected<std::string> token = LoadRigToken(rig);
  if (!token.ok()) {
    for (const RigNode& node : rig.nodes) results.push_back({node, false, token.error().message()});
    return results;
  }
  std::vector<std::future<Expected<NodeReply>>> pending;
  for (const RigNode& node : rig.nodes) {
    pending.push_back(std::async(std::launch::async, [&, control = node.control] {
      return session.empty() ? PostNodeStop(control, *token, rig.http_timeout_ms)
                             : PostNodeSession(control, session, *token, rig.http_timeout_ms);
    }));
  }
  for (std::size_t i = 0; i < rig.nodes.size(); ++i) {
    ArmResult result;
    result.node = rig.nodes[i];
    Expected<NodeReply> reply = pending[i].get();
    if (!reply.ok()) {
      result.message = reply.error().message();
    } else if (reply->http_status != 200) {
      const json& body = reply->body;
      const std::string detail = body.contains("error") && body["error"].is_string()
                                     ? body["error"].get<std::string>()
                                     : body.dump(-1, ' ', false, json::error_handler_t::replace);
      result.message = "HTTP " + std::to_string(reply->http_status) + ": " + detail;
      if (reply->http_status == 401 || reply->http_status == 403) {
        result.message += rig.token_file.empty() ? " (the rig file has no token_file)"
                                                 : " (check token_file " + rig.token_file + ")";
      }
    } else {
      result.ok = true;
      result.message = (session.empty() ? "stopped, now " : "armed, ") + std::string("session ") +
                       JsonString(reply->body, json::json_pointer("/session")) + ", state " +
                       JsonString(reply->body, json::json_pointer("/state"));
    }
    results.push_back(std::move(result));
  }
  return results;
}

}  // namespace

std::vector<ArmResult> ArmRig(const RigConfig& rig, const std::string& session) {
  return ChangeRig(rig, session);
}

std::vector<ArmResult> StopRig(const RigConfig& rig) {
  return ChangeRig(rig, "");
}

}  // namespace camrig
