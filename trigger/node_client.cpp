#include "trigger/node_client.h"

#include <httplib.h>
#include <netdb.h>

#include <cstdio>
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

// Why a connection failed, in the operator's words, with what to check.
std::string DescribeFailure(const std::string& base_url, httplib::Error error) {
  std::string host = base_url.substr(base_url.find("://") == std::string::npos ? 0 : base_url.find("://") + 3);
  host = host.substr(0, host.rfind(':'));
  if (error == httplib::Error::Connection) {
    addrinfo* found = nullptr;
    if (::getaddrinfo(host.c_str(), nullptr, nullptr, &found) != 0) {
      return "DNS: cannot resolve " + host + " (check the name in the rig file, /etc/hosts)";
    }
    ::freeaddrinfo(found);
    return "refused or unreachable (is camrig-node running there? systemctl status camrig-node; port right?)";
  }
  if (error == httplib::Error::ConnectionTimeout) {
    return "timeout connecting (host down, cable, or firewall?)";
  }
  if (error == httplib::Error::Read) return "no reply in time (node overloaded or hung? journalctl -u camrig-node)";
  return httplib::to_string(error);
}

Expected<NodeReply> ToReply(const std::string& what, const std::string& base_url, const httplib::Result& result) {
  if (!result) return Error(Errc::kUnavailable, what + ": " + DescribeFailure(base_url, result.error()));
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
    return ToReply(what, base_url, fn(client));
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

std::string FormatStatusTable(const std::vector<NodeStatusRow>& rows) {
  std::ostringstream out;
  char line[320];
  std::snprintf(line, sizeof line, "%-10s %-8s %-10s %-16s %-6s %-7s %-6s %8s %6s %7s %6s %6s  %s\n", "node",
                "camera", "state", "session", "mode", "marker", "write", "triggers", "saved", "dropped",
                "spool", "queue", "camera");
  out << line;
  for (const NodeStatusRow& row : rows) {
    if (!row.reachable) {
      std::snprintf(line, sizeof line, "%-10s %-8s %-10s %s\n", row.node.name.c_str(),
                    row.node.camera_id.c_str(), "DOWN", row.error.c_str());
      out << line;
      continue;
    }
    const json& s = row.status;
    using P = json::json_pointer;
    const std::string marker = JsonTrue(s, P("/storage/marker_present")) ? "yes" : "MISSING";
    const std::string writable = JsonTrue(s, P("/storage/writable")) ? "yes" : "NO";
    const std::string camera =
        JsonString(s, P("/camera/description")) + " @ " + JsonString(s, P("/camera/frame_rate")) + " fps";
    std::snprintf(line, sizeof line, "%-10s %-8s %-10s %-16s %-6s %-7s %-6s %8s %6s %7s %6s %6s  %s\n",
                  row.node.name.c_str(), JsonString(s, P("/camera_id")).c_str(),
                  JsonString(s, P("/state")).c_str(), JsonString(s, P("/session")).c_str(),
                  JsonString(s, P("/mode")).c_str(), marker.c_str(), writable.c_str(),
                  JsonString(s, P("/counters/triggers")).c_str(), JsonString(s, P("/counters/saved")).c_str(),
                  JsonString(s, P("/counters/dropped")).c_str(), JsonString(s, P("/spool/files")).c_str(),
                  JsonString(s, P("/queue_depth")).c_str(), camera.c_str());
    out << line;
    if (JsonString(s, P("/camera_id"), row.node.camera_id) != row.node.camera_id) {
      out << "  warning: " << row.node.name << " reports camera_id " << JsonString(s, P("/camera_id"))
          << ", rig config says " << row.node.camera_id << "\n";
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
