#include "capture/writer_pool.h"

#include <spdlog/spdlog.h>
#include <sys/eventfd.h>

#include <cerrno>

namespace camrig {

WriterPool::WriterPool(const WriterOptions& options, FrameSink* sink)
    : options_(options),
      encoder_(EncodeOptions{options.format, options.png_compression, options.encoder}),
      sink_(sink) {}

WriterPool::~WriterPool() {
  Finish();
}

Status WriterPool::Start() {
  completion_fd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!completion_fd_.valid()) return SystemError("eventfd for writer completions", errno);
  for (int i = 0; i < std::max(1, options_.threads); ++i) threads_.emplace_back([this] { Run(); });
  return OkStatus();
}

bool WriterPool::TrySubmit(FrameRecord&& record, std::uint64_t session_generation) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ || frames_.size() + in_progress_ >= options_.queue_frames) return false;
    frames_.push_back(FrameJob{std::move(record), session_generation});
  }
  wake_.notify_one();
  return true;
}

void WriterPool::SubmitManifest(std::string session, std::string camera_id, std::string text) {
  {
    std::lock_guard lock(mutex_);
    // Only the newest manifest of a camera folder matters.
    for (auto& m : manifests_) {
      if (m.session == session && m.camera_id == camera_id) {
        m.text = std::move(text);
        return;
      }
    }
    manifests_.push_back(ManifestJob{std::move(session), std::move(camera_id), std::move(text)});
  }
  wake_.notify_one();
}

void WriterPool::RequestDrain() {
  {
    std::lock_guard lock(mutex_);
    if (drain_requested_) return;
    drain_requested_ = true;
  }
  wake_.notify_one();
}

void WriterPool::TakeCompletions(std::vector<WriteCompletion>* out) {
  std::uint64_t count = 0;
  while (::read(completion_fd_.get(), &count, sizeof(count)) < 0 && errno == EINTR) {
  }
  std::lock_guard lock(mutex_);
  out->insert(out->end(), completions_.begin(), completions_.end());
  completions_.clear();
}

std::size_t WriterPool::queue_depth() const {
  std::lock_guard lock(mutex_);
  return frames_.size() + in_progress_;
}

void WriterPool::Complete(const WriteCompletion& completion) {
  {
    std::lock_guard lock(mutex_);
    completions_.push_back(completion);
  }
  const std::uint64_t one = 1;
  while (::write(completion_fd_.get(), &one, sizeof(one)) < 0 && errno == EINTR) {
  }
}

void WriterPool::Run() {
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock,
               [this] { return stopping_ || !frames_.empty() || !manifests_.empty() || drain_requested_; });
    if (!frames_.empty()) {
      FrameJob job = std::move(frames_.front());
      frames_.pop_front();
      ++in_progress_;
      lock.unlock();
      WriteCompletion done{job.session_generation, job.record.trigger_index, false};
      auto encoded = encoder_.Encode(job.record.image);
      if (!encoded.ok()) {
        sink_->CountDropped();
        spdlog::error("writer: DROPPED frame {} of session {}: {}", job.record.frame_index,
                      job.record.session, encoded.error().message());
      } else {
        bool spooled = false;
        // WriteFrame counts and logs its own failures.
        done.written = sink_->WriteFrame(job.record, *encoded, &spooled).ok();
      }
      job.record.image.release();
      Complete(done);
      lock.lock();
      --in_progress_;
      continue;
    }
    if (!manifests_.empty()) {
      ManifestJob job = std::move(manifests_.front());
      manifests_.pop_front();
      lock.unlock();
      if (Status s = sink_->WriteManifest(job.session, job.camera_id, job.text); !s.ok()) {
        spdlog::error("writer: manifest of {}/{}: {}", job.session, job.camera_id, s.error().message());
      }
      lock.lock();
      continue;
    }
    if (drain_requested_) {
      lock.unlock();
      auto moved = sink_->DrainSpool();
      if (!moved.ok()) spdlog::warn("writer: {}", moved.error().message());
      lock.lock();
      drain_requested_ = false;
      continue;
    }
    if (stopping_) return;
  }
}

void WriterPool::Finish() {
  {
    std::lock_guard lock(mutex_);
    if (threads_.empty()) return;
    stopping_ = true;
  }
  wake_.notify_all();
  for (auto& t : threads_) t.join();
  threads_.clear();
}

}  // namespace camrig
