// bench_writers: sustained rate of the node's frame writers for full-resolution Pi v2 frames
// (3280x2464, 8-bit grey) per format, against the raw write bandwidth of the same disk.
//
// Each frame goes through the capture library exactly as in the daemon: EncodeImage() then
// FrameSink::WriteFrame() (temporary name, fsync, rename, directory fsync; image then sidecar). The
// frame is a synthetic speckle image (Gaussian dots + 0.4 % noise), which compresses like the real
// thing, not like a flat test card. Raw bandwidth: the same number of bytes per frame written with
// write() + fsync() to a fresh file, dd conv=fsync style.
//
// Usage: bench_writers [--dir DIR] [--frames N] [--threads 1,2]
#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <thread>

// CLI11's inlined string splitting trips GCC 12's -Wnull-dereference (a false positive in its code).
#include "capture/frame_sink.h"
#include "capture/frame_writer.h"
#include "common/atomic_file.h"
#include "common/cli.h"
#include "common/clock.h"

namespace camrig {
namespace {
namespace fs = std::filesystem;

constexpr int kWidth = 3280;
constexpr int kHeight = 2464;

cv::Mat SpeckleFrame(std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat dots = cv::Mat::zeros(kHeight, kWidth, CV_32FC1);
  const int count = kWidth * kHeight / 40;  // about one dot per 40 px, radius 1.5..3.5 px
  for (int i = 0; i < count; ++i) {
    const cv::Point centre(rng.uniform(0, kWidth), rng.uniform(0, kHeight));
    cv::circle(dots, centre, rng.uniform(1, 4), cv::Scalar(rng.uniform(0.6, 1.0)), cv::FILLED, cv::LINE_AA);
  }
  cv::GaussianBlur(dots, dots, cv::Size(0, 0), 1.0);
  cv::Mat noise(kHeight, kWidth, CV_32FC1);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.004);
  dots = dots * 0.85 + 0.08 + noise;
  cv::Mat grey;
  dots.convertTo(grey, CV_8UC1, 255.0);
  return grey;
}

struct FormatCase {
  const char* label;
  ImageFormat format;
  int png_level;
};

struct Result {
  double seconds = 0;
  double encode_s = 0;  // summed over threads
  double write_s = 0;
  std::uint64_t bytes = 0;
  int frames = 0;
};

Expected<Result> RunWriters(const fs::path& dir, const FormatCase& fc, const cv::Mat& frame, int frames,
                            int threads) {
  StorageConfig storage;
  storage.path = (dir / "storage").string();
  storage.format = fc.format;
  storage.png_compression = fc.png_level;
  SpoolConfig spool;
  spool.path = (dir / "spool").string();
  CAMRIG_RETURN_IF_ERROR(MakeDirectories(storage.path));
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(storage.path + "/" + storage.marker, "bench\n"));
  NodeCounters counters;
  FrameSink sink(storage, spool, &counters);
  CAMRIG_RETURN_IF_ERROR(sink.Init());

  std::atomic<int> next{0};
  std::atomic<std::int64_t> encode_ns{0}, write_ns{0}, bytes{0};
  std::atomic<bool> failed{false};
  std::string error;
  std::mutex error_mutex;
  auto worker = [&] {
    while (true) {
      const int i = next.fetch_add(1);
      if (i >= frames || failed) return;
      FrameRecord record;
      record.session = "bench";
      record.camera_id = "cam0";
      record.host = "bench";
      record.format = fc.format;
      record.frame_index = static_cast<std::uint64_t>(i);
      record.capture_order = static_cast<std::uint64_t>(i);
      char stem[32];
      std::snprintf(stem, sizeof stem, "cam0_%06d", i);
      record.stem = stem;
      record.image = frame;
      const Nanos t0 = MonotonicNow();
      Expected<std::vector<unsigned char>> encoded = EncodeImage(frame, fc.format, fc.png_level);
      const Nanos t1 = MonotonicNow();
      bool spooled = false;
      Status written = encoded.ok() ? sink.WriteFrame(record, *encoded, &spooled) : Status(encoded.error());
      const Nanos t2 = MonotonicNow();
      if (!written.ok() || spooled) {
        std::lock_guard<std::mutex> lock(error_mutex);
        error = written.ok() ? "frame went to the spool" : written.error().message();
        failed = true;
        return;
      }
      encode_ns += t1 - t0;
      write_ns += t2 - t1;
      bytes += static_cast<std::int64_t>(encoded->size());
    }
  };
  const Nanos start = MonotonicNow();
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  Result result;
  result.seconds = (MonotonicNow() - start) / 1e9;
  if (failed) return Error(Errc::kIo, error);
  result.encode_s = encode_ns / 1e9;
  result.write_s = write_ns / 1e9;
  result.bytes = static_cast<std::uint64_t>(bytes.load());
  result.frames = frames;
  std::error_code ec;
  fs::remove_all(dir / "storage", ec);
  fs::remove_all(dir / "spool", ec);
  return result;
}

// dd if=/dev/zero of=FILE bs=FRAME count=1 conv=fsync, `frames` times, one file per frame.
Expected<double> RawWriteMBps(const fs::path& dir, std::size_t frame_bytes, int frames) {
  std::vector<unsigned char> buffer(frame_bytes, 0x5a);
  const Nanos start = MonotonicNow();
  for (int i = 0; i < frames; ++i) {
    const fs::path path = dir / ("raw-" + std::to_string(i));
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return SystemError("open " + path.string(), errno);
    std::size_t done = 0;
    while (done < buffer.size()) {
      const ssize_t n = ::write(fd, buffer.data() + done, buffer.size() - done);
      if (n < 0) {
        const int err = errno;
        ::close(fd);
        return SystemError("write " + path.string(), err);
      }
      done += static_cast<std::size_t>(n);
    }
    if (::fsync(fd) != 0) {
      const int err = errno;
      ::close(fd);
      return SystemError("fsync " + path.string(), err);
    }
    ::close(fd);
  }
  const double seconds = (MonotonicNow() - start) / 1e9;
  for (int i = 0; i < frames; ++i) fs::remove(dir / ("raw-" + std::to_string(i)));
  return static_cast<double>(frame_bytes) * frames / seconds / 1e6;
}

int Main(int argc, char** argv) {
  CLI::App app{"bench_writers: frame writer throughput per format vs raw disk bandwidth"};
  std::string dir = (fs::current_path() / ("camrig-bench-writers-" + std::to_string(getpid()))).string();
  int frames = 6;
  std::vector<int> thread_counts = {1, 2};
  app.add_option("--dir", dir, "Scratch directory on the disk to measure (removed afterwards)");
  app.add_option("--frames", frames, "Frames per format and thread count")->check(CLI::Range(1, 1000));
  app.add_option("--threads", thread_counts, "Writer thread counts")->delimiter(',');
  CLI11_PARSE(app, argc, argv);

  std::error_code ec;
  fs::create_directories(dir, ec);
  const cv::Mat frame = SpeckleFrame(2020);
  const std::size_t raw_bytes = frame.total();
  Expected<double> raw = RawWriteMBps(dir, raw_bytes, frames * 2);
  if (!raw.ok()) {
    std::fprintf(stderr, "bench_writers: %s\n", raw.error().message().c_str());
    return 1;
  }
  std::printf("disk under %s: raw write + fsync of %zu-byte files: %.1f MB/s = %.1f frames/s\n\n",
              dir.c_str(), raw_bytes, *raw, *raw * 1e6 / static_cast<double>(raw_bytes));
  std::printf("| %-8s | %7s | %8s | %9s | %11s | %11s | %9s | %7s |\n", "format", "threads", "frames/s",
              "MB/s out", "encode ms/f", "write ms/f", "file MB", "vs raw");
  std::printf(
      "|----------|---------|----------|-----------|-------------|-------------|-----------|---------|\n");
  const FormatCase cases[] = {{"png-1", ImageFormat::kPng, 1},
                              {"png-3", ImageFormat::kPng, 3},
                              {"png-6", ImageFormat::kPng, 6},
                              {"tiff", ImageFormat::kTiff, 0},
                              {"pgm", ImageFormat::kPgm, 0}};
  int failures = 0;
  for (const FormatCase& fc : cases) {
    for (const int threads : thread_counts) {
      Expected<Result> r = RunWriters(dir, fc, frame, frames, threads);
      if (!r.ok()) {
        std::fprintf(stderr, "bench_writers: %s: %s\n", fc.label, r.error().message().c_str());
        ++failures;
        continue;
      }
      const double fps = r->frames / r->seconds;
      const double mbps = static_cast<double>(r->bytes) / r->seconds / 1e6;
      std::printf("| %-8s | %7d | %8.2f | %9.1f | %11.1f | %11.1f | %9.2f | %6.0f%% |\n", fc.label, threads,
                  fps, mbps, 1e3 * r->encode_s / r->frames, 1e3 * r->write_s / r->frames,
                  static_cast<double>(r->bytes) / r->frames / 1e6, 100.0 * mbps / *raw);
    }
  }
  fs::remove_all(dir, ec);
  return failures == 0 ? 0 : 1;
}

}  // namespace
}  // namespace camrig

int main(int argc, char** argv) {
  return camrig::Main(argc, argv);
}
