#include "capture/frame_sink.h"

#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <tuple>

#include "common/atomic_file.h"

namespace camrig {
namespace fs = std::filesystem;
namespace {

constexpr std::uint64_t kSidecarAllowance = 2048;  // a sidecar is ~1 KiB; reserve this much spool for it

bool IsImageName(const std::string& name) {
  for (const char* ext : {".png", ".tiff", ".pgm"}) {
    const std::string e(ext);
    if (name.size() > e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0) return true;
  }
  return false;
}

std::string StemOf(const std::string& name) {
  const auto dot = name.rfind('.');
  return dot == std::string::npos ? name : name.substr(0, dot);
}

// Subdirectories (not hidden) of dir, or nothing when it cannot be read.
std::vector<std::string> SubdirNames(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    std::error_code type_ec;
    if (!name.empty() && name[0] != '.' && it->is_directory(type_ec)) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

// (next_frame_index from the manifest, number of frame images) in dir.
std::pair<std::uint64_t, std::uint64_t> NextIndexIn(const std::string& dir) {
  std::uint64_t next = 0;
  auto text = ReadFileToString(dir + "/manifest.json");
  if (text.ok()) {
    try {
      const auto json = nlohmann::json::parse(*text);
      next = std::max(next, json.value("next_frame_index", std::uint64_t{0}));
    } catch (const nlohmann::json::exception& e) {
      spdlog::warn("storage: ignoring unreadable {}/manifest.json: {}", dir, e.what());
    }
  }
  std::uint64_t images = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (!name.empty() && name[0] != '.' && IsImageName(name)) ++images;
  }
  return {next, images};
}

}  // namespace

FrameSink::FrameSink(StorageConfig storage, SpoolConfig spool, NodeCounters* counters)
    : storage_(std::move(storage)),
      spool_(std::move(spool)),
      counters_(counters),
      limit_bytes_(static_cast<std::uint64_t>(spool_.limit_mb) * 1024 * 1024) {}

Status FrameSink::Init() {
  if (Status made = MakeDirectories(spool_.path); !made.ok()) {
    return std::move(made).error().WithContext("spool.path " + spool_.path);
  }
  if (::access(spool_.path.c_str(), W_OK) != 0)
    return SystemError("spool.path " + spool_.path + " is not writable", errno);
  CAMRIG_RETURN_IF_ERROR(IndexLeftovers());
  CheckStorage();
  return OkStatus();
}

Status FrameSink::IndexLeftovers() {
  struct Found {
    Nanos mtime;
    std::string relative_dir;
    std::string stem;
    SpoolEntry entry;
  };
  std::vector<Found> found;
  std::map<std::pair<std::string, std::string>, std::size_t> by_stem;
  for (const auto& session : SubdirNames(spool_.path)) {
    for (const auto& camera : SubdirNames(spool_.path + "/" + session)) {
      const std::string rel = session + "/" + camera;
      const std::string dir = spool_.path + "/" + rel;
      std::error_code ec;
      for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        const std::string full = dir + "/" + name;
        if (name.empty()) continue;
        if (name[0] == '.') {
          // A temporary file of a write that a crash interrupted: never a complete frame.
          spdlog::warn("spool: removing interrupted write {}", full);
          ::unlink(full.c_str());
          continue;
        }
        const bool image = IsImageName(name);
        const bool sidecar = !image && name != "manifest.json" && name.size() > 5 &&
                             name.compare(name.size() - 5, 5, ".json") == 0;
        if (!image && !sidecar) continue;
        struct stat st {};
        if (::stat(full.c_str(), &st) != 0) continue;
        const auto key = std::make_pair(rel, StemOf(name));
        auto [pos, inserted] = by_stem.emplace(key, found.size());
        if (inserted)
          found.push_back(Found{FromTimespec(st.st_mtim), rel, key.second, SpoolEntry{rel, "", "", 0}});
        Found& f = found[pos->second];
        (image ? f.entry.image_name : f.entry.sidecar_name) = name;
        f.entry.bytes += static_cast<std::uint64_t>(st.st_size);
        if (image) f.mtime = FromTimespec(st.st_mtim);  // order by the image, written first
      }
    }
  }
  std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) {
    return std::tie(a.mtime, a.relative_dir, a.stem) < std::tie(b.mtime, b.relative_dir, b.stem);
  });
  std::lock_guard lock(mutex_);
  for (std::size_t i = 0; i < found.size(); ++i) {
    spool_bytes_ += found[i].entry.bytes;
    spooled_.emplace(OrderKey{0, i}, std::move(found[i].entry));
  }
  if (!found.empty()) {
    spdlog::info("spool: {} frames ({} bytes) left by an earlier run wait in {}", found.size(), spool_bytes_,
                 spool_.path);
  }
  return OkStatus();
}

StorageState FrameSink::CheckStorage() {
  StorageState s;
  struct stat st {};
  s.path_exists = ::stat(storage_.path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
  s.marker_present = s.path_exists && ::access((storage_.path + "/" + storage_.marker).c_str(), F_OK) == 0;
  s.writable = s.path_exists && ::access(storage_.path.c_str(), W_OK) == 0;
  const bool ok = s.marker_present && s.writable;
  const bool was_ok = storage_ok_.exchange(ok);
  if (ok != was_ok) {
    if (ok) {
      spdlog::info("storage: {} is available (marker {} present, writable)", storage_.path, storage_.marker);
    } else {
      spdlog::warn("storage: {} unavailable ({}): frames go to the spool {}", storage_.path,
                   !s.path_exists      ? "path missing"
                   : !s.marker_present ? "marker " + storage_.marker + " missing"
                                       : "not writable",
                   spool_.path);
    }
  }
  std::lock_guard lock(mutex_);
  state_ = s;
  return s;
}

StorageState FrameSink::storage_state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

SpoolState FrameSink::spool_state() const {
  std::lock_guard lock(mutex_);
  SpoolState s;
  for (const auto& [key, e] : spooled_)
    s.files += (e.image_name.empty() ? 0 : 1) + (e.sidecar_name.empty() ? 0 : 1);
  s.bytes = spool_bytes_;
  s.limit_bytes = limit_bytes_;
  return s;
}

bool FrameSink::spool_empty() const {
  std::lock_guard lock(mutex_);
  return spooled_.empty();
}

void FrameSink::MarkStorageUnavailable(const Error& why) {
  if (storage_ok_.exchange(false)) {
    spdlog::error("storage: write failed, using the spool until the next check: {}", why.message());
  }
}

Status FrameSink::WriteTo(const std::string& root, const FrameRecord& record,
                          const std::vector<unsigned char>& encoded, bool spooled) {
  const std::string dir = root + "/" + record.session + "/" + record.camera_id;
  CAMRIG_RETURN_IF_ERROR(MakeDirectories(dir));
  const std::string image_path = dir + "/" + record.image_name();
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(image_path, encoded.data(), encoded.size()));
  // The sidecar's counters include this frame.
  CounterValues counters = counters_->Snapshot();
  ++counters.saved;
  if (spooled) ++counters.spooled;
  const std::string sidecar = SidecarJson(record, spooled, counters).dump(2) + "\n";
  if (Status s = WriteFileAtomic(dir + "/" + record.sidecar_name(), sidecar); !s.ok()) {
    ::unlink(image_path.c_str());  // a frame is its image and its sidecar, or nothing
    return s;
  }
  return OkStatus();
}

Status FrameSink::WriteFrame(const FrameRecord& record, const std::vector<unsigned char>& encoded,
                             bool* spooled) {
  *spooled = false;
  if (storage_ok_.load()) {
    Status s = WriteTo(storage_.path, record, encoded, false);
    if (s.ok()) {
      counters_->saved.fetch_add(1);
      return OkStatus();
    }
    MarkStorageUnavailable(s.error());
  }

  const std::uint64_t need = encoded.size() + kSidecarAllowance;
  {
    std::lock_guard lock(mutex_);
    if (spool_bytes_ + spool_reserved_ + need > limit_bytes_) {
      counters_->dropped.fetch_add(1);
      spdlog::error("spool FULL ({} of {} bytes): DROPPED frame {} of session {} (trigger {})", spool_bytes_,
                    limit_bytes_, record.frame_index, record.session, record.trigger_index);
      return Error(Errc::kUnavailable, "spool full: frame " + record.image_name() + " dropped");
    }
    spool_reserved_ += need;
    spool_writes_in_flight_.fetch_add(1);
  }
  Status s = WriteTo(spool_.path, record, encoded, true);
  {
    std::lock_guard lock(mutex_);
    spool_reserved_ -= need;
    if (s.ok()) {
      const std::string rel = record.session + "/" + record.camera_id;
      struct stat st {};
      const std::string sidecar_path = spool_.path + "/" + rel + "/" + record.sidecar_name();
      const std::uint64_t sidecar_bytes =
          ::stat(sidecar_path.c_str(), &st) == 0 ? static_cast<std::uint64_t>(st.st_size) : kSidecarAllowance;
      const std::uint64_t bytes = encoded.size() + sidecar_bytes;
      spooled_.emplace(OrderKey{1, record.capture_order},
                       SpoolEntry{rel, record.image_name(), record.sidecar_name(), bytes});
      spool_bytes_ += bytes;
    }
    spool_writes_in_flight_.fetch_sub(1);
  }
  if (!s.ok()) {
    counters_->dropped.fetch_add(1);
    spdlog::error("spool write FAILED: DROPPED frame {} of session {}: {}", record.frame_index,
                  record.session, s.error().message());
    return std::move(s).error().WithContext("spool");
  }
  counters_->saved.fetch_add(1);
  counters_->spooled.fetch_add(1);
  *spooled = true;
  return OkStatus();
}

Status FrameSink::WriteManifest(const std::string& session, const std::string& camera_id,
                                const std::string& text) {
  const std::string rel = session + "/" + camera_id;
  if (storage_ok_.load()) {
    Status s = MakeDirectories(storage_.path + "/" + rel);
    if (s.ok()) s = WriteFileAtomic(storage_.path + "/" + rel + "/manifest.json", text);
    if (s.ok()) return OkStatus();
    MarkStorageUnavailable(s.error());
  }
  CAMRIG_RETURN_IF_ERROR(MakeDirectories(spool_.path + "/" + rel));
  return WriteFileAtomic(spool_.path + "/" + rel + "/manifest.json", text);
}

Expected<std::size_t> FrameSink::DrainSpool() {
  std::unique_lock drain(drain_mutex_, std::try_to_lock);
  if (!drain.owns_lock()) return std::size_t{0};
  std::size_t moved = 0;
  while (storage_ok_.load()) {
    // An older frame may still be landing in the spool: wait for it rather than overtake it.
    if (spool_writes_in_flight_.load() > 0) return moved;
    SpoolEntry entry;
    OrderKey key;
    {
      std::lock_guard lock(mutex_);
      if (spooled_.empty()) break;
      key = spooled_.begin()->first;
      entry = spooled_.begin()->second;
    }
    const std::string from_dir = spool_.path + "/" + entry.relative_dir;
    const std::string to_dir = storage_.path + "/" + entry.relative_dir;
    Status s = MakeDirectories(to_dir);
    for (const std::string* name : {&entry.image_name, &entry.sidecar_name}) {  // image first
      if (!s.ok() || name->empty()) continue;
      s = MoveFileAtomic(from_dir + "/" + *name, to_dir + "/" + *name);
      if (s.ok() && name == &entry.image_name) entry.image_name.clear();
    }
    if (!s.ok()) {
      MarkStorageUnavailable(s.error());
      std::lock_guard lock(mutex_);
      spooled_[key] = entry;  // what is left of it (the sidecar, if the image moved)
      return std::move(s).error().WithContext("moving spooled frames to storage");
    }
    {
      std::lock_guard lock(mutex_);
      spooled_.erase(key);
      spool_bytes_ -= std::min(spool_bytes_, entry.bytes);
    }
    ++moved;
  }
  if (!storage_ok_.load() || !spool_empty()) return moved;

  // Every frame is across: the storage's manifest wins; a manifest only the spool has moves over.
  for (const auto& session : SubdirNames(spool_.path)) {
    const std::string session_dir = spool_.path + "/" + session;
    for (const auto& camera : SubdirNames(session_dir)) {
      const std::string dir = session_dir + "/" + camera;
      const std::string spooled_manifest = dir + "/manifest.json";
      const std::string stored_manifest = storage_.path + "/" + session + "/" + camera + "/manifest.json";
      if (::access(spooled_manifest.c_str(), F_OK) == 0) {
        if (::access(stored_manifest.c_str(), F_OK) == 0) {
          ::unlink(spooled_manifest.c_str());
        } else if (Status s = MakeDirectories(storage_.path + "/" + session + "/" + camera); s.ok()) {
          if (Status m = MoveFileAtomic(spooled_manifest, stored_manifest); !m.ok()) {
            spdlog::warn("spool: {}", m.error().message());
          }
        }
      }
      ::rmdir(dir.c_str());  // only succeeds when empty
    }
    ::rmdir(session_dir.c_str());
  }
  if (moved > 0) {
    spdlog::info("spool: moved {} frames to storage {}", moved, storage_.path);
    drains_completed_.fetch_add(1);
  }
  return moved;
}

std::uint64_t FrameSink::NextFrameIndex(const std::string& session, const std::string& camera_id) const {
  const std::string rel = "/" + session + "/" + camera_id;
  const auto [stored_next, stored_images] = NextIndexIn(storage_.path + rel);
  const auto [spooled_next, spooled_images] = NextIndexIn(spool_.path + rel);
  return std::max({stored_next, spooled_next, stored_images + spooled_images});
}

}  // namespace camrig
