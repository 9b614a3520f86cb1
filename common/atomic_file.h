// Files that readers never see half-written: data goes to a hidden temporary name in the same
// directory, is fsync'ed, then renamed over the final name, and the directory is fsync'ed so the
// rename itself survives a power cut.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "common/status.h"

namespace camrig {

Status WriteFileAtomic(const std::string& path, const void* data, std::size_t size);
inline Status WriteFileAtomic(const std::string& path, std::string_view text) {
  return WriteFileAtomic(path, text.data(), text.size());
}

// Moves a finished file to another directory (possibly another filesystem) so that it appears there
// atomically; the source is removed only once the destination is durable.
Status MoveFileAtomic(const std::string& from, const std::string& to);

Status FsyncDirectory(const std::string& dir);

// mkdir -p.
Status MakeDirectories(const std::string& path);

Expected<std::string> ReadFileToString(const std::string& path);

}  // namespace camrig
