// Bounds for a cpp-httplib server that shares a machine with capture (the node's control API, the
// master service): fixed worker threads, a short accept queue, read/write/keep-alive timeouts and a
// body limit. docs/control-api.md "Limits" says why each value.
#pragma once

#include <cstddef>
#include <string>
#include <thread>

#include "common/status.h"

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

// Binds `server` to address:port (0: any free port), runs its loop on `*thread` and returns the bound
// port once the loop runs: httplib's stop() is a no-op before that, so a stop right after the start
// would leave the join waiting forever. Errors name `who` ("control", "master").
Expected<int> ListenInBackground(httplib::Server& server, const std::string& address, int port,
                                 const std::string& who, std::thread* thread);

}  // namespace camrig
