#include "capture/environment_check.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "capture/frame_sink.h"

namespace camrig {
namespace {

bool IsDirectory(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

// The nearest existing ancestor of path (the spool is created on start if missing).
std::string ExistingAncestor(std::string path) {
  while (!path.empty() && !IsDirectory(path)) {
    const auto slash = path.find_last_of('/');
    path = slash == 0 ? "/" : path.substr(0, slash);
    if (path == "/") break;
  }
  return path.empty() ? "/" : path;
}

}  // namespace

std::vector<std::string> CheckNodeEnvironment(const NodeConfig& config) {
  std::vector<std::string> problems;
  const StorageConfig& storage = config.storage;
  const std::string marker = storage.path + "/" + storage.marker;
  if (!IsDirectory(storage.path)) {
    problems.push_back("storage: storage.path " + storage.path + " does not exist or is not a directory");
  } else {
    if (const std::string mount = CheckMountPoint(storage); !mount.empty()) {
      problems.push_back("storage: storage.path " + storage.path + ": " + mount);
    }
    if (::access(marker.c_str(), F_OK) != 0) {
      problems.push_back("storage: marker " + marker +
                         " is missing (share not mounted? frames would go to the spool)");
    }
    if (::access(storage.path.c_str(), W_OK) != 0) {
      problems.push_back("storage: storage.path " + storage.path +
                         " is not writable: " + std::strerror(errno));
    }
  }
  if (IsDirectory(config.spool.path)) {
    if (::access(config.spool.path.c_str(), W_OK) != 0) {
      problems.push_back("spool: spool.path " + config.spool.path +
                         " is not writable: " + std::strerror(errno));
    }
  } else {
    const std::string parent = ExistingAncestor(config.spool.path);
    if (::access(parent.c_str(), W_OK) != 0) {
      problems.push_back("spool: spool.path " + config.spool.path + " does not exist and " + parent +
                         " is not writable");
    }
  }

  if (auto edges = OpenEdgeSource(config.trigger.line); !edges.ok()) {
    problems.push_back("trigger: " + edges.error().message());
  }
  if (auto camera = OpenCamera(config.camera); !camera.ok()) {
    problems.push_back("camera: " + camera.error().message());
  }
  return problems;
}

}  // namespace camrig
