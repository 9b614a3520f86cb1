// Bounds for a cpp-httplib server that shares a machine with capture (the node's control API, the
// master service): fixed worker threads, a short accept queue, read/write/keep-alive timeouts and a
// body limit. docs/control-api.md "Limits" says why each value.
#pragma once

#include <cstddef>

namespace httplib {
class Server;
}

namespace camrig {

struct HttpLimits {
  int worker_threads = 4;
  int queued_connections = 16;  // accepted, waiting for a worker; beyond it the accept thread waits
  int read_timeout_ms = 2000;   // per read, also the idle time of a kept-alive connection
  int write_timeout_ms = 2000;
  int keep_alive_requests = 20;
  std::size_t max_body_bytes = 4096;
};

// Installs the bounded task queue and the timeouts and body limit on `server` (before listening).
void ApplyHttpLimits(httplib::Server& server, const HttpLimits& limits);

}  // namespace camrig
