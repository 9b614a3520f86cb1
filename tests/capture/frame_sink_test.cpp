// Storage guard, spool and writer threads on real directories under /tmp (one per test and process).
#include "capture/frame_sink.h"

#include <gtest/gtest.h>
#include <sys/inotify.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "capture/writer_pool.h"
#include "common/atomic_file.h"

namespace camrig {
namespace {
namespace fs = std::filesystem;

class FrameSinkTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = "/tmp/camrig-sink-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(root_);
    storage_.path = root_ + "/storage";
    storage_.format = ImageFormat::kPgm;
    spool_.path = root_ + "/spool";
    spool_.limit_mb = 64;
    fs::create_directories(storage_.path);
  }
  void TearDown() override { fs::remove_all(root_); }

  void SetMarker(bool present) {
    const std::string marker = storage_.path + "/" + storage_.marker;
    if (present) {
      std::ofstream(marker) << "camrig\n";
    } else {
      fs::remove(marker);
    }
  }

  FrameRecord Record(std::uint64_t index, std::uint64_t order, int width = 64, int height = 48) {
    FrameRecord r;
    r.session = "s1";
    r.camera_id = "cam0";
    r.host = "node0";
    r.format = storage_.format;
    r.frame_index = index;
    r.capture_order = order;
    r.stem = "cam0_" + std::to_string(1000000 + index).substr(1);
    r.image = cv::Mat(height, width, CV_8UC1);
    cv::randu(r.image, 0, 256);
    return r;
  }

  static std::vector<unsigned char> Encode(const FrameRecord& r) {
    auto bytes = EncodeImage(r.image, r.format, 1);
    EXPECT_TRUE(bytes.ok());
    return *bytes;
  }

  std::string CameraDir(const std::string& root) const { return root + "/s1/cam0"; }

  std::string root_;
  StorageConfig storage_;
  SpoolConfig spool_;
  NodeCounters counters_;
};

nlohmann::json ReadJson(const std::string& path) {
  auto text = ReadFileToString(path);
  EXPECT_TRUE(text.ok()) << path;
  return nlohmann::json::parse(text.ok() ? *text : "null");
}

TEST_F(FrameSinkTest, MarkerPresentWritesImageAndSidecarToStorage) {
  SetMarker(true);
  FrameSink sink(storage_, spool_, &counters_);
  ASSERT_TRUE(sink.Init().ok());
  EXPECT_TRUE(sink.storage_available());
  const FrameRecord r = Record(0, 0);
  bool spooled = true;
  ASSERT_TRUE(sink.WriteFrame(r, Encode(r), &spooled).ok());
  EXPECT_FALSE(spooled);
  const cv::Mat back = cv::imread(CameraDir(storage_.path) + "/cam0_000000.pgm", cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(cv::norm(back, r.image, cv::NORM_INF), 0.0);
  const auto sidecar = ReadJson(CameraDir(storage_.path) + "/cam0_000000.json");
  EXPECT_EQ(sidecar["spooled"], false);
  EXPECT_EQ(sidecar["file"], "cam0_000000.pgm");
  EXPECT_EQ(sidecar["counters"]["saved"], 1);
  EXPECT_EQ(counters_.saved.load(), 1u);
  EXPECT_EQ(counters_.spooled.load(), 0u);
  EXPECT_FALSE(fs::exists(CameraDir(spool_.path)));
}

TEST_F(FrameSinkTest, MarkerMissingSpoolsThenMovesInCaptureOrderImageBeforeSidecar) {
  SetMarker(false);  // the share is "unmounted": its mount point must stay empty
  FrameSink sink(storage_, spool_, &counters_);
  ASSERT_TRUE(sink.Init().ok());
  EXPECT_FALSE(sink.storage_available());
  // Writer threads may finish out of order: capture order 2 lands first.
  for (std::uint64_t order : {2u, 0u, 1u}) {
    const FrameRecord r = Record(order, order);
    bool spooled = false;
    ASSERT_TRUE(sink.WriteFrame(r, Encode(r), &spooled).ok());
    EXPECT_TRUE(spooled);
  }
  EXPECT_EQ(counters_.spooled.load(), 3u);
  EXPECT_EQ(sink.spool_state().files, 6u);
  EXPECT_FALSE(fs::exists(storage_.path + "/s1"));
  EXPECT_EQ(ReadJson(CameraDir(spool_.path) + "/cam0_000001.json")["spooled"], true);

  // Still missing: a drain moves nothing.
  auto none = sink.DrainSpool();
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(*none, 0u);

  SetMarker(true);
  EXPECT_TRUE(sink.CheckStorage().marker_present);
  fs::create_directories(CameraDir(storage_.path));
  const int inotify = ::inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  ASSERT_GE(inotify, 0);
  ASSERT_GE(::inotify_add_watch(inotify, CameraDir(storage_.path).c_str(), IN_MOVED_TO), 0);
  auto moved = sink.DrainSpool();
  ASSERT_TRUE(moved.ok()) << moved.error().message();
  EXPECT_EQ(*moved, 3u);

  std::vector<std::string> arrivals;
  alignas(inotify_event) char buffer[8192];
  ssize_t n;
  while ((n = ::read(inotify, buffer, sizeof(buffer))) > 0) {
    for (char* p = buffer; p < buffer + n;) {
      const auto* event = reinterpret_cast<const inotify_event*>(p);
      const std::string name = event->len > 0 ? std::string(event->name) : "";
      if (!name.empty() && name[0] != '.') arrivals.push_back(name);
      p += sizeof(inotify_event) + event->len;
    }
  }
  ::close(inotify);
  EXPECT_EQ(arrivals, (std::vector<std::string>{"cam0_000000.pgm", "cam0_000000.json", "cam0_000001.pgm",
                                                "cam0_000001.json", "cam0_000002.pgm", "cam0_000002.json"}));
  EXPECT_TRUE(sink.spool_empty());
  EXPECT_EQ(sink.spool_state().bytes, 0u);
  for (int i = 0; i < 3; ++i) {
    const std::string stem = CameraDir(storage_.path) + "/cam0_00000" + std::to_string(i);
    EXPECT_FALSE(cv::imread(stem + ".pgm", cv::IMREAD_UNCHANGED).empty());
    EXPECT_EQ(ReadJson(stem + ".json")["frame_index"], i);
  }
  EXPECT_FALSE(fs::exists(CameraDir(spool_.path)));  // emptied folders are removed
}

TEST_F(FrameSinkTest, SpoolLimitDropsAndCountsLoudly) {
  SetMarker(false);
  spool_.limit_mb = 1;
  FrameSink sink(storage_, spool_, &counters_);
  ASSERT_TRUE(sink.Init().ok());
  // 640x480 8-bit PGM = 307 215 bytes: three fit in 1 MiB (with the sidecar allowance), a fourth not.
  int written = 0, dropped = 0;
  for (std::uint64_t i = 0; i < 5; ++i) {
    const FrameRecord r = Record(i, i, 640, 480);
    bool spooled = false;
    if (sink.WriteFrame(r, Encode(r), &spooled).ok()) {
      ++written;
    } else {
      ++dropped;
    }
  }
  EXPECT_EQ(written, 3);
  EXPECT_EQ(dropped, 2);
  EXPECT_EQ(counters_.dropped.load(), 2u);
  EXPECT_EQ(counters_.spooled.load(), 3u);
  EXPECT_LE(sink.spool_state().bytes, sink.spool_state().limit_bytes);
}

TEST_F(FrameSinkTest, StorageWriteFailureFallsBackToSpool) {
  SetMarker(true);
  FrameSink sink(storage_, spool_, &counters_);
  ASSERT_TRUE(sink.Init().ok());
  std::ofstream(storage_.path + "/s1") << "a file where the session folder should be";
  const FrameRecord r = Record(0, 0);
  bool spooled = false;
  ASSERT_TRUE(sink.WriteFrame(r, Encode(r), &spooled).ok());
  EXPECT_TRUE(spooled);
  EXPECT_FALSE(sink.storage_available());  // until the next check
  EXPECT_TRUE(fs::exists(CameraDir(spool_.path) + "/cam0_000000.pgm"));
}

TEST_F(FrameSinkTest, LeftoversOfAnEarlierRunAreIndexedAndInterruptedWritesRemoved) {
  fs::create_directories(CameraDir(spool_.path));
  SetMarker(false);
  {
    FrameSink first(storage_, spool_, &counters_);
    ASSERT_TRUE(first.Init().ok());
    for (std::uint64_t i = 0; i < 2; ++i) {
      const FrameRecord r = Record(i, i);
      bool spooled = false;
      ASSERT_TRUE(first.WriteFrame(r, Encode(r), &spooled).ok());
    }
  }
  const std::string partial = CameraDir(spool_.path) + "/.cam0_000002.pgm.tmp999";
  std::ofstream(partial) << "half a frame";
  SetMarker(true);
  FrameSink second(storage_, spool_, &counters_);
  ASSERT_TRUE(second.Init().ok());
  EXPECT_FALSE(fs::exists(partial));
  EXPECT_EQ(second.spool_state().files, 4u);
  auto moved = second.DrainSpool();
  ASSERT_TRUE(moved.ok());
  EXPECT_EQ(*moved, 2u);
  EXPECT_TRUE(fs::exists(CameraDir(storage_.path) + "/cam0_000001.json"));
}

TEST_F(FrameSinkTest, NextFrameIndexContinuesAfterExistingFrames) {
  SetMarker(true);
  FrameSink sink(storage_, spool_, &counters_);
  ASSERT_TRUE(sink.Init().ok());
  EXPECT_EQ(sink.NextFrameIndex("s1", "cam0"), 0u);
  for (std::uint64_t i = 0; i < 3; ++i) {
    const FrameRecord r = Record(i, i);
    bool spooled = false;
    ASSERT_TRUE(sink.WriteFrame(r, Encode(r), &spooled).ok());
  }
  EXPECT_EQ(sink.NextFrameIndex("s1", "cam0"), 3u);
  ASSERT_TRUE(sink.WriteManifest("s1", "cam0", R"({"next_frame_index": 10})").ok());
  EXPECT_EQ(sink.NextFrameIndex("s1", "cam0"), 10u);
}

TEST_F(FrameSinkTest, ReadersNeverSeeAPartialFileOrASidecarBeforeItsImage) {
  SetMarker(true);
  FrameSink sink(storage_, spool_, &counters_);
  ASSERT_TRUE(sink.Init().ok());
  std::atomic<bool> done{false};
  std::atomic<int> checked{0};
  std::vector<std::string> problems;
  std::thread reader([&] {
    const std::string dir = CameraDir(storage_.path);
    while (!done.load()) {
      std::error_code ec;
      for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.empty() || name[0] == '.' || name == "manifest.json") continue;
        const std::string path = dir + "/" + name;
        if (name.ends_with(".pgm")) {
          const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
          if (m.empty() || m.rows != 480) problems.push_back("partial image " + name);
        } else if (name.ends_with(".json")) {
          auto text = ReadFileToString(path);
          if (!text.ok() || !nlohmann::json::accept(*text)) problems.push_back("partial sidecar " + name);
          const std::string image = path.substr(0, path.size() - 5) + ".pgm";
          if (!fs::exists(image)) problems.push_back("sidecar before image " + name);
        }
        ++checked;
      }
    }
  });
  for (std::uint64_t i = 0; i < 40; ++i) {
    const FrameRecord r = Record(i, i, 640, 480);
    bool spooled = false;
    ASSERT_TRUE(sink.WriteFrame(r, Encode(r), &spooled).ok());
  }
  done = true;
  reader.join();
  EXPECT_TRUE(problems.empty()) << problems.front();
  EXPECT_GT(checked.load(), 0);
}

TEST_F(FrameSinkTest, WriterPoolBoundsItsQueueAndWritesEverythingQueuedOnFinish) {
  SetMarker(true);
  FrameSink sink(storage_, spool_, &counters_);
  ASSERT_TRUE(sink.Init().ok());
  WriterOptions options;
  options.threads = 2;
  options.queue_frames = 3;
  options.format = ImageFormat::kPng;
  storage_.format = ImageFormat::kPng;
  WriterPool pool(options, &sink);
  // Not started yet: nothing consumes, so the bound is exact.
  int accepted = 0;
  for (std::uint64_t i = 0; i < 5; ++i) accepted += pool.TrySubmit(Record(i, i), 1) ? 1 : 0;
  EXPECT_EQ(accepted, 3);
  EXPECT_EQ(pool.queue_depth(), 3u);
  pool.SubmitManifest("s1", "cam0", "{\"camrig_manifest\": 1}\n");
  ASSERT_TRUE(pool.Start().ok());
  pool.Finish();
  EXPECT_EQ(pool.queue_depth(), 0u);
  std::vector<WriteCompletion> completions;
  pool.TakeCompletions(&completions);
  EXPECT_EQ(completions.size(), 3u);
  for (const auto& c : completions) EXPECT_TRUE(c.written);
  EXPECT_EQ(counters_.saved.load(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_FALSE(cv::imread(CameraDir(storage_.path) + "/cam0_00000" + std::to_string(i) + ".png").empty());
  }
  EXPECT_TRUE(fs::exists(CameraDir(storage_.path) + "/manifest.json"));
}

}  // namespace
}  // namespace camrig
