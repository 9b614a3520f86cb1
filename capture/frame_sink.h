// FrameSink: where a finished frame goes. The storage guard sends frames to the network share only
// while `storage.path/<marker>` exists — an unmounted share leaves an empty mount point on the SD
// card that must never fill up — and otherwise to the bounded local spool (same SESSION/CAMERA tree).
// When the marker is back, spooled files move to storage in capture order, image before sidecar.
//
// Thread-safe: the writer threads call WriteFrame/WriteManifest/DrainSpool, the poll loop calls
// CheckStorage on its timer (a stat and an access; never per frame) and reads the state.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "capture/capture_types.h"
#include "capture/frame_writer.h"
#include "capture/node_config.h"
#include "common/status.h"

namespace camrig {

struct StorageState {
  bool path_exists = false;
  bool marker_present = false;
  bool writable = false;
};

struct SpoolState {
  std::uint64_t files = 0;  // frame files (images + sidecars) waiting to move
  std::uint64_t bytes = 0;
  std::uint64_t limit_bytes = 0;
};

class FrameSink {
 public:
  FrameSink(StorageConfig storage, SpoolConfig spool, NodeCounters* counters);

  // Creates the spool directory and indexes what an earlier run left in it (oldest first), so it
  // is moved before anything new. Checks the storage once.
  Status Init();

  // Re-checks the marker and writability (poll-loop timer; also after a write failure).
  StorageState CheckStorage();
  bool storage_available() const { return storage_ok_.load(); }
  StorageState storage_state() const;
  SpoolState spool_state() const;

  // Writes the image (already encoded), then its sidecar, each atomically, to storage or, failing
  // that, to the spool. Counts saved / spooled / dropped. *spooled tells where it went.
  Status WriteFrame(const FrameRecord& record, const std::vector<unsigned char>& encoded, bool* spooled);

  // A frame lost before it reached the sink (encoding failed).
  void CountDropped() { counters_->dropped.fetch_add(1); }

  // manifest.json of SESSION/CAMERA, wherever frames go now.
  Status WriteManifest(const std::string& session, const std::string& camera_id, const std::string& text);

  // Moves spooled files to storage, oldest first, while the storage is available. Returns how many
  // frames moved. Stops at the first failure (and marks the storage unavailable).
  Expected<std::size_t> DrainSpool();
  bool spool_empty() const;
  std::uint64_t drains_completed() const { return drains_completed_.load(); }

  // The next frame index for SESSION/CAMERA: one past the highest in its manifests (storage and
  // spool), so a re-armed session or a restarted daemon never overwrites a frame.
  std::uint64_t NextFrameIndex(const std::string& session, const std::string& camera_id) const;

  const StorageConfig& storage_config() const { return storage_; }
  const SpoolConfig& spool_config() const { return spool_; }

 private:
  struct SpoolEntry {
    std::string relative_dir;  // SESSION/CAMERA
    std::string image_name;
    std::string sidecar_name;  // empty if an earlier run left an image without its sidecar
    std::uint64_t bytes = 0;
  };
  using OrderKey = std::pair<int, std::uint64_t>;  // (0 = left by an earlier run, 1 = this run), order

  Status WriteTo(const std::string& root, const FrameRecord& record,
                 const std::vector<unsigned char>& encoded, bool spooled);
  void MarkStorageUnavailable(const Error& why);
  Status IndexLeftovers();

  StorageConfig storage_;
  SpoolConfig spool_;
  NodeCounters* counters_;
  std::uint64_t limit_bytes_;

  std::atomic<bool> storage_ok_{false};
  std::atomic<std::uint64_t> drains_completed_{0};
  std::atomic<int> spool_writes_in_flight_{0};

  mutable std::mutex mutex_;  // guards everything below
  StorageState state_;
  std::map<OrderKey, SpoolEntry> spooled_;
  std::uint64_t spool_bytes_ = 0;
  std::uint64_t spool_reserved_ = 0;  // bytes being written now
  std::mutex drain_mutex_;            // one drain at a time
};

}  // namespace camrig
