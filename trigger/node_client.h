// Client side of the node control API (docs/contracts.md): GET /status and POST /session, with short
// timeouts so that one unreachable node does not stall `camrig status` for the whole rig.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/status.h"
#include "trigger/rig_config.h"

namespace camrig {

struct NodeReply {
  int http_status = 0;
  nlohmann::json body;  // the node's status JSON
};

// `base_url` is http://HOST:PORT. Connection failures are Errc::kUnavailable, non-JSON replies kParse.
Expected<NodeReply> GetNodeStatus(const std::string& base_url, int timeout_ms);
// `token`: the rig's shared token (sent as Authorization: Bearer); "" sends none.
Expected<NodeReply> PostNodeSession(const std::string& base_url, const std::string& session,
                                    const std::string& token, int timeout_ms);
// Any JSON request to a node or the master: GET `path`, or POST `body` with the token.
Expected<NodeReply> GetJson(const std::string& base_url, const std::string& path, int timeout_ms);
Expected<NodeReply> PostJson(const std::string& base_url, const std::string& path, const nlohmann::json& body,
                             const std::string& token, int timeout_ms);

// GET `path` (with its query) and the raw body, for images: an error unless the reply is 200.
Expected<std::string> GetNodeBytes(const std::string& base_url, const std::string& path, int timeout_ms);
Expected<NodeReply> PostNodeStop(const std::string& base_url, const std::string& token, int timeout_ms);

// One row of `camrig status`.
struct NodeStatusRow {
  RigNode node;
  bool reachable = false;
  std::string error;  // why it is down, when !reachable
  nlohmann::json status;
  bool healthy() const;  // reachable, storage marker present and writable
};

std::vector<NodeStatusRow> QueryRigStatus(const RigConfig& rig);
std::string FormatStatusTable(const std::vector<NodeStatusRow>& rows);

struct ArmResult {
  RigNode node;
  bool ok = false;
  std::string message;
};
// Arms (or, with an empty session, stops) every node in parallel, with the rig's token.
std::vector<ArmResult> ArmRig(const RigConfig& rig, const std::string& session);
std::vector<ArmResult> StopRig(const RigConfig& rig);

}  // namespace camrig
