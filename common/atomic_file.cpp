#include "common/atomic_file.h"

#include <fcntl.h>
#include <stdio.h>  // renameat2
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/unique_fd.h"

namespace camrig {
namespace {

std::atomic<std::uint64_t> temp_counter{0};

// ("dir", "base") of a relative or absolute path; dir is "" when there is no slash.
std::pair<std::string, std::string> SplitName(const std::string& name) {
  const auto slash = name.find_last_of('/');
  if (slash == std::string::npos) return {"", name};
  return {slash == 0 ? "/" : name.substr(0, slash), name.substr(slash + 1)};
}

std::string Join(const std::string& dir, const std::string& base) {
  if (dir.empty()) return base;
  return dir == "/" ? "/" + base : dir + "/" + base;
}

// Unique per process and call, so two threads (or two runs of a restarted daemon) never share one.
std::string TempNameFor(const std::string& name) {
  const auto [dir, base] = SplitName(name);
  return Join(dir, "." + base + ".tmp" + std::to_string(::getpid()) + "." +
                       std::to_string(temp_counter.fetch_add(1)));
}

Status WriteAll(int fd, const void* data, std::size_t size, const std::string& path) {
  const auto* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = ::write(fd, p, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return SystemError("writing " + path, errno);
    }
    p += n;
    size -= static_cast<std::size_t>(n);
  }
  return OkStatus();
}

Status FsyncDirAt(int dir_fd, const std::string& what, const std::string& relative) {
  UniqueFd fd(
      ::openat(dir_fd, relative.empty() ? "." : relative.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!fd.valid()) return SystemError("opening directory " + Join(what, relative), errno);
  if (::fsync(fd.get()) != 0 && errno != EINVAL) return SystemError("fsync " + Join(what, relative), errno);
  return OkStatus();
}

// Gives `from` the name `to` in the same filesystem. kRefuse never replaces: RENAME_NOREPLACE, or
// link()+unlink() where the filesystem does not implement it.
int RenameAt(int from_dir, const std::string& from, int to_dir, const std::string& to, Existing existing) {
  if (existing == Existing::kReplace) return ::renameat(from_dir, from.c_str(), to_dir, to.c_str());
  if (::renameat2(from_dir, from.c_str(), to_dir, to.c_str(), RENAME_NOREPLACE) == 0) return 0;
  if (errno != EINVAL && errno != ENOSYS && errno != EOPNOTSUPP) return -1;
  if (::linkat(from_dir, from.c_str(), to_dir, to.c_str(), 0) != 0) return -1;
  ::unlinkat(from_dir, from.c_str(), 0);
  return 0;
}

Expected<UniqueFd> OpenDirOf(const std::string& path) {
  const std::string dir = SplitName(path).first;
  UniqueFd fd(::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!fd.valid()) return SystemError("opening directory " + (dir.empty() ? std::string(".") : dir), errno);
  return fd;
}

}  // namespace

bool IsAtomicTemporaryName(std::string_view name) {
  return name.size() > 1 && name[0] == '.' && name.find(".tmp") != std::string_view::npos;
}

Status FsyncDirectory(const std::string& dir) {
  return FsyncDirAt(AT_FDCWD, "", dir);
}

Status WriteFileAtomicAt(int dir_fd, const std::string& what, const std::string& name, const void* data,
                         std::size_t size, Existing existing) {
  const std::string tmp = TempNameFor(name);
  const std::string shown_tmp = Join(what, tmp);
  {
    UniqueFd fd(::openat(dir_fd, tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644));
    if (!fd.valid()) return SystemError("creating " + shown_tmp, errno);
    Status written = WriteAll(fd.get(), data, size, shown_tmp);
    if (written.ok() && ::fsync(fd.get()) != 0) written = SystemError("fsync " + shown_tmp, errno);
    if (!written.ok()) {
      ::unlinkat(dir_fd, tmp.c_str(), 0);
      return written;
    }
  }
  if (RenameAt(dir_fd, tmp, dir_fd, name, existing) != 0) {
    const int err = errno;
    ::unlinkat(dir_fd, tmp.c_str(), 0);
    return SystemError("renaming " + shown_tmp + " to " + Join(what, name), err);
  }
  return FsyncDirAt(dir_fd, what, SplitName(name).first);
}

Status WriteFileAtomic(const std::string& path, const void* data, std::size_t size, Existing existing) {
  CAMRIG_ASSIGN_OR_RETURN(UniqueFd dir, OpenDirOf(path));
  const auto [dir_name, base] = SplitName(path);
  return WriteFileAtomicAt(dir.get(), dir_name.empty() ? "." : dir_name, base, data, size, existing);
}

Status MoveFileAtomicAt(int from_dir, const std::string& from_name, int to_dir, const std::string& to_what,
                        const std::string& to_name, Existing existing) {
  const std::string shown_to = Join(to_what, to_name);
  if (RenameAt(from_dir, from_name, to_dir, to_name, existing) == 0)
    return FsyncDirAt(to_dir, to_what, SplitName(to_name).first);
  if (errno != EXDEV) return SystemError("moving " + from_name + " to " + shown_to, errno);
  // Across filesystems (spool on the SD card, storage on NFS): copy durably, then remove.
  CAMRIG_ASSIGN_OR_RETURN(std::string bytes, ReadFileToStringAt(from_dir, from_name));
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomicAt(to_dir, to_what, to_name, bytes.data(), bytes.size(), existing));
  if (::unlinkat(from_dir, from_name.c_str(), 0) != 0) return SystemError("removing " + from_name, errno);
  return OkStatus();
}

Status MoveFileAtomic(const std::string& from, const std::string& to, Existing existing) {
  CAMRIG_ASSIGN_OR_RETURN(UniqueFd to_dir, OpenDirOf(to));
  const auto [to_dir_name, to_base] = SplitName(to);
  return MoveFileAtomicAt(AT_FDCWD, from, to_dir.get(), to_dir_name.empty() ? "." : to_dir_name, to_base,
                          existing);
}

Status MakeDirectories(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) return Error(Errc::kIo, "creating directory " + path + ": " + ec.message());
  return OkStatus();
}

Status MakeDirectoriesAt(int dir_fd, const std::string& what, const std::string& relative) {
  UniqueFd current;
  int at = dir_fd;
  std::string done = what;
  std::size_t start = 0;
  while (start < relative.size()) {
    auto end = relative.find('/', start);
    if (end == std::string::npos) end = relative.size();
    const std::string part = relative.substr(start, end - start);
    start = end + 1;
    if (part.empty() || part == ".") continue;
    done = Join(done, part);
    if (::mkdirat(at, part.c_str(), 0755) != 0 && errno != EEXIST)
      return SystemError("creating directory " + done, errno);
    UniqueFd next(::openat(at, part.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC));
    if (!next.valid()) return SystemError("opening directory " + done, errno);
    current = std::move(next);
    at = current.get();
  }
  return OkStatus();
}

Expected<std::string> ReadFileToStringAt(int dir_fd, const std::string& name) {
  UniqueFd fd(::openat(dir_fd, name.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return SystemError("opening " + name, errno);
  std::string out;
  char buffer[65536];
  for (;;) {
    const ssize_t n = ::read(fd.get(), buffer, sizeof(buffer));
    if (n < 0) {
      if (errno == EINTR) continue;
      return SystemError("reading " + name, errno);
    }
    if (n == 0) break;
    out.append(buffer, static_cast<std::size_t>(n));
  }
  return out;
}

Expected<std::string> ReadFileToString(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return SystemError("opening " + path, errno);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return Error(Errc::kIo, "reading " + path);
  return buffer.str();
}

}  // namespace camrig
