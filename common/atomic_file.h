// Files that readers never see half-written: data goes to a hidden temporary name in the same
// directory (unique per process, thread and call: `.NAME.tmp<pid>.<n>`), is fsync'ed, then renamed to
// the final name, and the directory is fsync'ed so the rename itself survives a power cut.
//
// Frames use Existing::kRefuse: the final name is claimed with renameat2(RENAME_NOREPLACE), or with
// link()+unlink() where the filesystem lacks it (NFS, older kernels), so an existing file is never
// replaced — the call fails with Errc::kAlreadyExists and the temporary is removed.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "common/status.h"

namespace camrig {

enum class Existing { kReplace, kRefuse };

Status WriteFileAtomic(const std::string& path, const void* data, std::size_t size,
                       Existing existing = Existing::kReplace);
inline Status WriteFileAtomic(const std::string& path, std::string_view text,
                              Existing existing = Existing::kReplace) {
  return WriteFileAtomic(path, text.data(), text.size(), existing);
}

// The same under a directory fd: `name` is relative to dir_fd (it may contain '/'); nothing is
// resolved through the path dir_fd was opened by, so writes cannot land elsewhere if that path is
// re-mounted or removed meanwhile. `what` names the directory in errors.
Status WriteFileAtomicAt(int dir_fd, const std::string& what, const std::string& name, const void* data,
                         std::size_t size, Existing existing);

// Moves a finished file to another directory (possibly another filesystem) so that it appears there
// atomically; the source is removed only once the destination is durable.
Status MoveFileAtomic(const std::string& from, const std::string& to, Existing existing = Existing::kReplace);
Status MoveFileAtomicAt(int from_dir, const std::string& from_name, int to_dir, const std::string& to_what,
                        const std::string& to_name, Existing existing);

// Is `name` one of this module's temporaries (`.X.tmpN...`)? Left behind only by a crash.
bool IsAtomicTemporaryName(std::string_view name);

Status FsyncDirectory(const std::string& dir);

// mkdir -p.
Status MakeDirectories(const std::string& path);
// mkdir -p of `relative` under dir_fd; never creates dir_fd's own directory.
Status MakeDirectoriesAt(int dir_fd, const std::string& what, const std::string& relative);

Expected<std::string> ReadFileToString(const std::string& path);
Expected<std::string> ReadFileToStringAt(int dir_fd, const std::string& name);

}  // namespace camrig
