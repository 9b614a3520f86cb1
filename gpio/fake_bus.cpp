#include "gpio/fake_bus.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "common/unique_fd.h"

namespace camrig {
namespace {

constexpr const char* kMarker = ".camrig-bus";
constexpr std::uint32_t kWireMagic = 0x43524745;  // "CRGE"
constexpr const char* kSocketSuffix = ".sock";

// One edge as sent to subscribers. Sent as bytes; both ends are on the same machine.
struct WireEdge {
  std::uint32_t magic = kWireMagic;
  std::uint32_t level = 0;  // physical level after the edge
  std::int64_t timestamp = 0;
  std::uint64_t rising = 0;  // physical rising edges so far, this one included
  std::uint64_t falling = 0;
};

struct LineState {
  bool level = false;  // physical
  std::uint64_t rising = 0;
  std::uint64_t falling = 0;
};

struct LinePaths {
  std::string state;
  std::string driver;
  std::string dir;
};

LinePaths PathsFor(const std::string& bus, const std::string& line) {
  return {bus + "/" + line + ".state", bus + "/" + line + ".driver", bus + "/" + line + ".d"};
}

Status CheckBusExists(const std::string& bus) {
  struct stat st {};
  if (::stat(bus.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    return Error(Errc::kUnavailable, "fake GPIO bus '" + bus +
                                         "' does not exist: create the junction-box directory first "
                                         "(CreateFakeBus, or mkdir -p " +
                                         bus + ") or point bus_path at the master's bus");
  }
  return OkStatus();
}

// Holds flock on a file for a scope.
class FileLock {
 public:
  FileLock(int fd, int operation) : fd_(fd) { locked_ = FlockRetry(operation) == 0; }
  ~FileLock() {
    if (locked_) ::flock(fd_, LOCK_UN);
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  bool locked() const { return locked_; }

 private:
  int FlockRetry(int operation) {
    int rc;
    do rc = ::flock(fd_, operation);
    while (rc != 0 && errno == EINTR);
    return rc;
  }
  int fd_;
  bool locked_ = false;
};

// Caller holds the lock.
Expected<LineState> ReadState(int fd, const std::string& path) {
  char buf[128] = {};
  const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
  if (n < 0) return SystemError("reading " + path, errno);
  LineState state;
  if (n == 0) return state;  // a line nobody has driven yet is low
  int level = 0;
  std::uint64_t rising = 0;
  std::uint64_t falling = 0;
  if (std::sscanf(buf, "level=%d rising=%" SCNu64 " falling=%" SCNu64, &level, &rising, &falling) != 3 ||
      (level != 0 && level != 1)) {
    return Error(Errc::kParse,
                 path + ": not a fake GPIO line state: '" + std::string(buf, static_cast<size_t>(n)) + "'");
  }
  state.level = level == 1;
  state.rising = rising;
  state.falling = falling;
  return state;
}

// Caller holds the exclusive lock.
Status WriteState(int fd, const std::string& path, const LineState& state) {
  char buf[128];
  const int len = std::snprintf(buf, sizeof(buf), "level=%d rising=%" PRIu64 " falling=%" PRIu64 "\n",
                                state.level ? 1 : 0, state.rising, state.falling);
  if (::pwrite(fd, buf, static_cast<size_t>(len), 0) != len) return SystemError("writing " + path, errno);
  if (::ftruncate(fd, len) != 0) return SystemError("truncating " + path, errno);
  return OkStatus();
}

// Outputs open the state for writing; inputs only read it (flock works on a read-only descriptor), so a
// node may subscribe to a line whose state file another user created.
Expected<UniqueFd> OpenStateFile(const std::string& path, bool for_writing) {
  UniqueFd fd(::open(path.c_str(), (for_writing ? O_RDWR : O_RDONLY) | O_CLOEXEC));
  if (!fd.valid() && errno == ENOENT) {
    fd.reset(::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666));  // empty: a line never driven is low
    if (fd.valid()) ::fchmod(fd.get(), 0666);
  }
  if (!fd.valid()) return SystemError("opening " + path, errno);
  return fd;
}

Status MakeLineDir(const std::string& dir) {
  if (::mkdir(dir.c_str(), 0777) == 0) {
    ::chmod(dir.c_str(), 01777);  // like /tmp: anyone may subscribe, nobody removes others' sockets
  } else if (errno != EEXIST) {
    return SystemError("creating " + dir, errno);
  }
  return OkStatus();
}

Expected<sockaddr_un> SocketAddress(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof(addr.sun_path)) {
    return Error(Errc::kInvalidArgument, "fake GPIO bus socket path '" + path + "' is longer than " +
                                             std::to_string(sizeof(addr.sun_path) - 1) +
                                             " bytes: use a shorter bus_path");
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return addr;
}

const sockaddr* AsSockaddr(const sockaddr_un* addr) {
  return reinterpret_cast<const sockaddr*>(addr);  // NOLINT: the sockets API is untyped
}

bool IsSocketName(const char* name) {
  const std::size_t len = std::strlen(name);
  const std::size_t suffix = std::strlen(kSocketSuffix);
  return name[0] != '.' && len > suffix && std::strcmp(name + len - suffix, kSocketSuffix) == 0;
}

// Calls fn(path) for every subscriber socket in dir.
template <typename Fn>
Status ForEachSubscriber(const std::string& dir, Fn&& fn) {
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) {
    if (errno == ENOENT) return OkStatus();
    return SystemError("listing " + dir, errno);
  }
  while (const dirent* entry = ::readdir(d)) {
    if (IsSocketName(entry->d_name)) fn(dir + "/" + entry->d_name);
  }
  ::closedir(d);
  return OkStatus();
}

std::string EdgeSelectName(EdgeSelect edge) {
  switch (edge) {
    case EdgeSelect::kRising:
      return "rising";
    case EdgeSelect::kFalling:
      return "falling";
    case EdgeSelect::kBoth:
      return "both";
  }
  return "?";
}

class FakeEdgeSource final : public EdgeSource {
 public:
  FakeEdgeSource(LineConfig config, UniqueFd state_fd, UniqueFd socket_fd, std::string socket_path)
      : config_(std::move(config)),
        paths_(PathsFor(config_.bus_path, config_.line)),
        state_fd_(std::move(state_fd)),
        socket_fd_(std::move(socket_fd)),
        socket_path_(std::move(socket_path)) {}
  ~FakeEdgeSource() override { ::unlink(socket_path_.c_str()); }

  int fd() const override { return socket_fd_.get(); }

  Status ReadEvents(std::vector<EdgeEvent>* out) override {
    for (;;) {
      WireEdge wire;
      const ssize_t n = ::recv(socket_fd_.get(), &wire, sizeof(wire), MSG_DONTWAIT);
      if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return OkStatus();
        if (errno == EINTR) continue;
        return SystemError("fake GPIO " + Describe() + ": receiving edges", errno);
      }
      if (static_cast<std::size_t>(n) != sizeof(wire) || wire.magic != kWireMagic) continue;  // not ours
      Deliver(wire, out);
    }
  }

  bool kernel_sequence() const override { return true; }
  Expected<bool> Level() override {
    FileLock lock(state_fd_.get(), LOCK_SH);
    if (!lock.locked()) return SystemError("locking " + paths_.state, errno);
    CAMRIG_ASSIGN_OR_RETURN(const LineState state, ReadState(state_fd_.get(), paths_.state));
    return state.level != config_.active_low;
  }

  std::string Describe() const override {
    return "fake:" + config_.bus_path + "/" + config_.line + " (" + EdgeSelectName(config_.edge) +
           (config_.active_low ? ", active-low" : "") + ")";
  }

 private:
  void Deliver(const WireEdge& wire, std::vector<EdgeEvent>* out) const {
    // Logical edges: active_low turns a physical rising edge into a falling one.
    const bool logical_rising = (wire.level == 1) != config_.active_low;
    const std::uint64_t logical_rising_count = config_.active_low ? wire.falling : wire.rising;
    const std::uint64_t logical_falling_count = config_.active_low ? wire.rising : wire.falling;
    EdgeEvent event;
    event.edge = logical_rising ? Edge::kRising : Edge::kFalling;
    event.timestamp = wire.timestamp;
    switch (config_.edge) {
      case EdgeSelect::kRising:
        if (!logical_rising) return;
        event.sequence = logical_rising_count;
        break;
      case EdgeSelect::kFalling:
        if (logical_rising) return;
        event.sequence = logical_falling_count;
        break;
      case EdgeSelect::kBoth:
        event.sequence = wire.rising + wire.falling;
        break;
    }
    out->push_back(event);
  }

  LineConfig config_;
  LinePaths paths_;
  UniqueFd state_fd_;
  UniqueFd socket_fd_;
  std::string socket_path_;
};

class FakeOutputLine final : public OutputLine {
 public:
  FakeOutputLine(LineConfig config, UniqueFd state_fd, UniqueFd driver_fd, UniqueFd send_fd)
      : config_(std::move(config)),
        paths_(PathsFor(config_.bus_path, config_.line)),
        state_fd_(std::move(state_fd)),
        driver_fd_(std::move(driver_fd)),
        send_fd_(std::move(send_fd)) {}

  Expected<Nanos> Drive(bool high) override {
    const bool physical = high != config_.active_low;
    FileLock lock(state_fd_.get(), LOCK_EX);
    if (!lock.locked()) return SystemError("locking " + paths_.state, errno);
    CAMRIG_ASSIGN_OR_RETURN(LineState state, ReadState(state_fd_.get(), paths_.state));
    if (state.level == physical) return MonotonicNow();  // no level change, no edge
    state.level = physical;
    (physical ? state.rising : state.falling)++;
    CAMRIG_RETURN_IF_ERROR(WriteState(state_fd_.get(), paths_.state, state));
    const Nanos now = MonotonicNow();  // the level is set: this is the edge

    WireEdge wire;
    wire.level = physical ? 1 : 0;
    wire.timestamp = now;
    wire.rising = state.rising;
    wire.falling = state.falling;
    // Sent while holding the lock so that every subscriber sees edges in state order.
    CAMRIG_RETURN_IF_ERROR(SendToSubscribers(wire));
    return now;
  }

  std::string Describe() const override {
    return "fake:" + config_.bus_path + "/" + config_.line + (config_.active_low ? " (active-low)" : "");
  }

 private:
  // One sendmmsg for all subscribers rather than a sendto each. The directory is listed on every edge:
  // a node that subscribed a moment ago gets the next edge.
  Status SendToSubscribers(const WireEdge& wire) {
    addresses_.clear();
    CAMRIG_RETURN_IF_ERROR(ForEachSubscriber(paths_.dir, [&](const std::string& path) {
      if (auto addr = SocketAddress(path); addr.ok()) addresses_.push_back(*addr);
    }));
    iovec iov{const_cast<WireEdge*>(&wire), sizeof(wire)};  // sendmmsg does not write it
    messages_.assign(addresses_.size(), mmsghdr{});
    for (std::size_t i = 0; i < addresses_.size(); ++i) {
      messages_[i].msg_hdr.msg_name = &addresses_[i];
      messages_[i].msg_hdr.msg_namelen = sizeof(sockaddr_un);
      messages_[i].msg_hdr.msg_iov = &iov;
      messages_[i].msg_hdr.msg_iovlen = 1;
    }
    // sendmmsg stops at the first failing message: report it, skip it, go on with the rest.
    for (std::size_t next = 0; next < messages_.size();) {
      const int sent =
          ::sendmmsg(send_fd_.get(), &messages_[next], static_cast<unsigned>(messages_.size() - next),
                     MSG_DONTWAIT | MSG_NOSIGNAL);
      if (sent > 0) {
        next += static_cast<std::size_t>(sent);
        continue;
      }
      if (errno == EINTR) continue;
      // EAGAIN: that subscriber's queue is full and it misses this edge, as with a kernel FIFO overflow.
      // ECONNREFUSED: nobody holds the socket any more (its process died without cleaning up).
      if (errno == ECONNREFUSED) ::unlink(addresses_[next].sun_path);
      ++next;
    }
    return OkStatus();
  }

  LineConfig config_;
  LinePaths paths_;
  UniqueFd state_fd_;
  UniqueFd driver_fd_;  // flock-held for the lifetime of this driver
  UniqueFd send_fd_;
  std::vector<sockaddr_un> addresses_;  // reused between edges
  std::vector<mmsghdr> messages_;
};

std::atomic<unsigned> g_socket_counter{0};

}  // namespace

Status ValidateFakeLineName(const std::string& line) {
  const bool ok_chars = std::all_of(line.begin(), line.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-' || c == '.';
  });
  if (line.empty() || line.size() > 64 || line[0] == '.' || !ok_chars) {
    return Error(Errc::kInvalidArgument,
                 "fake GPIO line name '" + line +
                     "' must be 1-64 characters of [A-Za-z0-9_.-], not starting with '.'");
  }
  return OkStatus();
}

Status CreateFakeBus(const std::string& bus_path) {
  if (bus_path.empty()) return Error(Errc::kInvalidArgument, "fake GPIO bus: empty path");
  std::error_code ec;
  std::filesystem::create_directories(bus_path, ec);
  if (ec) return Error(Errc::kIo, "creating fake GPIO bus '" + bus_path + "': " + ec.message());
  // Like /tmp: a master and nodes running as different users meet here (the sticky bit keeps each
  // user's files their own).
  std::filesystem::permissions(bus_path, std::filesystem::perms::all | std::filesystem::perms::sticky_bit,
                               ec);
  if (ec) return Error(Errc::kIo, "setting permissions of fake GPIO bus '" + bus_path + "': " + ec.message());
  const std::string marker = bus_path + "/" + kMarker;
  UniqueFd fd(::open(marker.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644));
  if (!fd.valid()) return SystemError("creating " + marker, errno);
  return OkStatus();
}

Status RemoveFakeBus(const std::string& bus_path) {
  std::error_code ec;
  if (!std::filesystem::exists(bus_path, ec)) return OkStatus();
  if (!std::filesystem::exists(bus_path + "/" + kMarker, ec)) {
    return Error(Errc::kInvalidArgument, "refusing to remove '" + bus_path + "': it has no " + kMarker +
                                             " marker, so it was not made by CreateFakeBus");
  }
  std::filesystem::remove_all(bus_path, ec);
  if (ec) return Error(Errc::kIo, "removing fake GPIO bus '" + bus_path + "': " + ec.message());
  return OkStatus();
}

Expected<std::unique_ptr<EdgeSource>> OpenFakeEdgeSource(const LineConfig& config) {
  CAMRIG_RETURN_IF_ERROR(ValidateFakeLineName(config.line));
  CAMRIG_RETURN_IF_ERROR(CheckBusExists(config.bus_path));
  const LinePaths paths = PathsFor(config.bus_path, config.line);
  CAMRIG_RETURN_IF_ERROR(MakeLineDir(paths.dir));
  CAMRIG_ASSIGN_OR_RETURN(UniqueFd state_fd, OpenStateFile(paths.state, /*for_writing=*/false));

  const std::string socket_path = paths.dir + "/" + std::to_string(::getpid()) + "-" +
                                  std::to_string(g_socket_counter.fetch_add(1)) + kSocketSuffix;
  CAMRIG_ASSIGN_OR_RETURN(const sockaddr_un addr, SocketAddress(socket_path));
  UniqueFd sock(::socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!sock.valid()) return SystemError("fake GPIO: creating a socket", errno);
  ::unlink(socket_path.c_str());  // left behind by a dead process that had our pid
  if (::bind(sock.get(), AsSockaddr(&addr), sizeof(addr)) != 0) {
    return SystemError("fake GPIO: binding " + socket_path, errno);
  }
  ::chmod(socket_path.c_str(), 0666);  // a master running as another user may drive this bus
  return std::unique_ptr<EdgeSource>(
      std::make_unique<FakeEdgeSource>(config, std::move(state_fd), std::move(sock), socket_path));
}

Expected<std::unique_ptr<OutputLine>> OpenFakeOutputLine(const LineConfig& config) {
  CAMRIG_RETURN_IF_ERROR(ValidateFakeLineName(config.line));
  CAMRIG_RETURN_IF_ERROR(CheckBusExists(config.bus_path));
  const LinePaths paths = PathsFor(config.bus_path, config.line);
  CAMRIG_RETURN_IF_ERROR(MakeLineDir(paths.dir));
  CAMRIG_ASSIGN_OR_RETURN(UniqueFd state_fd, OpenStateFile(paths.state, /*for_writing=*/true));

  UniqueFd driver_fd(::open(paths.driver.c_str(), O_RDONLY | O_CREAT | O_CLOEXEC, 0666));  // only flocked
  if (!driver_fd.valid()) return SystemError("opening " + paths.driver, errno);
  if (::flock(driver_fd.get(), LOCK_EX | LOCK_NB) != 0) {
    if (errno == EWOULDBLOCK) {
      return Error(Errc::kUnavailable, "fake GPIO line " + config.bus_path + "/" + config.line +
                                           " is already driven by another output (one driver per line)");
    }
    return SystemError("locking " + paths.driver, errno);
  }

  UniqueFd send_fd(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0));
  if (!send_fd.valid()) return SystemError("fake GPIO: creating a socket", errno);
  auto line =
      std::make_unique<FakeOutputLine>(config, std::move(state_fd), std::move(driver_fd), std::move(send_fd));
  CAMRIG_RETURN_IF_ERROR(line->Drive(false));
  return std::unique_ptr<OutputLine>(std::move(line));
}

Expected<std::size_t> CountFakeBusSubscribers(const std::string& bus_path, const std::string& line) {
  CAMRIG_RETURN_IF_ERROR(ValidateFakeLineName(line));
  CAMRIG_RETURN_IF_ERROR(CheckBusExists(bus_path));
  std::size_t live = 0;
  CAMRIG_RETURN_IF_ERROR(ForEachSubscriber(PathsFor(bus_path, line).dir, [&](const std::string& path) {
    const auto addr = SocketAddress(path);
    if (!addr.ok()) return;
    // connect() on a datagram socket sends nothing: it only checks that someone is bound there.
    UniqueFd probe(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0));
    if (!probe.valid()) return;
    if (::connect(probe.get(), AsSockaddr(&*addr), sizeof(sockaddr_un)) == 0) {
      ++live;
    } else if (errno == ECONNREFUSED) {
      ::unlink(path.c_str());
    }
  }));
  return live;
}

}  // namespace camrig
