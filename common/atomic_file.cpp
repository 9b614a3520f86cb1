#include "common/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/unique_fd.h"

namespace camrig {
namespace {

std::string DirName(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

std::string TempNameFor(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "" : path.substr(0, slash + 1);
  const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  return dir + "." + base + ".tmp" + std::to_string(::getpid());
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

}  // namespace

Status FsyncDirectory(const std::string& dir) {
  UniqueFd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!fd.valid()) return SystemError("opening directory " + dir, errno);
  if (::fsync(fd.get()) != 0 && errno != EINVAL) return SystemError("fsync " + dir, errno);
  return OkStatus();
}

Status WriteFileAtomic(const std::string& path, const void* data, std::size_t size) {
  const std::string tmp = TempNameFor(path);
  {
    UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
    if (!fd.valid()) return SystemError("creating " + tmp, errno);
    Status written = WriteAll(fd.get(), data, size, tmp);
    if (written.ok() && ::fsync(fd.get()) != 0) written = SystemError("fsync " + tmp, errno);
    if (!written.ok()) {
      ::unlink(tmp.c_str());
      return written;
    }
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return SystemError("renaming " + tmp + " to " + path, err);
  }
  return FsyncDirectory(DirName(path));
}

Status MoveFileAtomic(const std::string& from, const std::string& to) {
  if (::rename(from.c_str(), to.c_str()) == 0) return FsyncDirectory(DirName(to));
  if (errno != EXDEV) return SystemError("renaming " + from + " to " + to, errno);
  // Across filesystems (spool on the SD card, storage on NFS): copy durably, then remove.
  CAMRIG_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(from));
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(to, bytes.data(), bytes.size()));
  if (::unlink(from.c_str()) != 0) return SystemError("removing " + from, errno);
  return OkStatus();
}

Status MakeDirectories(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) return Error(Errc::kIo, "creating directory " + path + ": " + ec.message());
  return OkStatus();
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
