#include "camera/synthetic_camera.h"

#include <sys/eventfd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <limits>

#include "camera/backends.h"

namespace camrig {
namespace {

constexpr Nanos kMaxFrameDuration = 60 * kNanosPerSecond;

Status ParseSensorKeys(const YamlNode& section, SyntheticSensorConfig* sensor) {
  if (section.Has("phase_ns")) {
    std::string phase;
    CAMRIG_RETURN_IF_ERROR(section.Get("phase_ns", &phase));
    if (phase == "random") {
      sensor->phase_ns.reset();
    } else {
      Nanos value = 0;
      CAMRIG_RETURN_IF_ERROR(section.GetInRange("phase_ns", Nanos{0}, kMaxFrameDuration, &value, true));
      sensor->phase_ns = value;
    }
  }
  CAMRIG_RETURN_IF_ERROR(
      section.GetInRange("jitter_ns", Nanos{0}, 10 * kNanosPerMilli, &sensor->jitter_ns, false));
  CAMRIG_RETURN_IF_ERROR(
      section.GetInRange("line_time_ns", Nanos{100}, kNanosPerMilli, &sensor->line_time_ns, false));
  CAMRIG_RETURN_IF_ERROR(section.GetInRange("vblank_lines", 0, 100000, &sensor->vblank_lines, false));
  if (section.Has("epoch_ns")) {
    std::string epoch;
    CAMRIG_RETURN_IF_ERROR(section.Get("epoch_ns", &epoch));
    if (epoch == "start") {
      sensor->epoch_ns.reset();
    } else {
      Nanos value = 0;
      CAMRIG_RETURN_IF_ERROR(
          section.GetInRange("epoch_ns", Nanos{0}, std::numeric_limits<Nanos>::max(), &value, true));
      sensor->epoch_ns = value;
    }
  }
  std::int64_t seed = static_cast<std::int64_t>(sensor->seed);
  CAMRIG_RETURN_IF_ERROR(
      section.GetInRange("seed", std::int64_t{0}, std::numeric_limits<std::int64_t>::max(), &seed, false));
  sensor->seed = static_cast<std::uint64_t>(seed);
  CAMRIG_RETURN_IF_ERROR(section.GetInRange("buffers", 2, 64, &sensor->buffers, false));
  return OkStatus();
}

}  // namespace

Status ParseSyntheticConfig(const CameraSettings& settings, SyntheticCameraConfig* out) {
  const YamlNode section(
      settings.backend_options,
      settings.config_path.empty() ? std::string("synthetic") : settings.config_path,
      std::make_shared<const std::string>(settings.config_file.empty() ? std::string("(settings)")
                                                                       : settings.config_file));
  SyntheticCameraConfig config;
  if (section.raw().IsDefined() && !section.raw().IsNull()) {
    if (!section.IsMap()) return section.ErrorAt("", "expected a mapping");
    CAMRIG_RETURN_IF_ERROR(
        section.CheckKnownKeys({"scene", "board", "board_margin_mm", "speckle", "displacement", "intrinsics",
                                "pose", "noise_sigma", "blur_sigma_px", "background", "bit_depth", "phase_ns",
                                "jitter_ns", "line_time_ns", "vblank_lines", "epoch_ns", "seed", "buffers"}));
    CAMRIG_RETURN_IF_ERROR(ParseSensorKeys(section, &config.sensor));
  }
  CAMRIG_RETURN_IF_ERROR(ParseSceneConfig(section, settings.width, settings.height, &config.scene));
  *out = config;
  return OkStatus();
}

// --- SyntheticFrameSource ---

Expected<std::unique_ptr<SyntheticFrameSource>> SyntheticFrameSource::Create(const CameraSettings& settings) {
  SyntheticCameraConfig config;
  CAMRIG_RETURN_IF_ERROR(ParseSyntheticConfig(settings, &config));
  return Create(config);
}

Expected<std::unique_ptr<SyntheticFrameSource>> SyntheticFrameSource::Create(
    const SyntheticCameraConfig& config) {
  std::unique_ptr<SyntheticFrameSource> source(new SyntheticFrameSource());
  CAMRIG_ASSIGN_OR_RETURN(source->scene_, BuildScene(config.scene));
  CAMRIG_ASSIGN_OR_RETURN(source->renderer_,
                          StreamingRenderer::Create(source->scene_.camera, source->scene_.cam_from_world,
                                                    source->scene_.texture, config.scene.render));
  return source;
}

Status SyntheticFrameSource::Render(Nanos scene_time, std::uint64_t noise_seed, cv::Mat* out) const {
  return renderer_->Render(static_cast<double>(scene_time) / kNanosPerSecond, noise_seed, out);
}

Expected<cv::Mat> RenderSyntheticFrame(const CameraSettings& settings, Nanos scene_time) {
  CAMRIG_ASSIGN_OR_RETURN(auto source, SyntheticFrameSource::Create(settings));
  SyntheticCameraConfig config;
  CAMRIG_RETURN_IF_ERROR(ParseSyntheticConfig(settings, &config));
  cv::Mat frame;
  CAMRIG_RETURN_IF_ERROR(source->Render(scene_time, config.sensor.seed, &frame));
  return frame;
}

// --- SyntheticCamera ---

Expected<std::unique_ptr<SyntheticCamera>> SyntheticCamera::Create(const CameraSettings& settings) {
  std::unique_ptr<SyntheticCamera> camera(new SyntheticCamera());
  camera->settings_ = settings;
  CAMRIG_RETURN_IF_ERROR(ParseSyntheticConfig(settings, &camera->config_));
  if (!(settings.frame_rate > 0)) {
    return Error(Errc::kInvalidArgument, "synthetic camera: frame_rate must be > 0");
  }
  CAMRIG_ASSIGN_OR_RETURN(camera->source_, SyntheticFrameSource::Create(camera->config_));
  const int fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (fd < 0) return SystemError("synthetic camera: eventfd", errno);
  camera->event_fd_.reset(fd);
  camera->frame_duration_ =
      camera->QuantiseFrameDuration(static_cast<Nanos>(std::llround(kNanosPerSecond / settings.frame_rate)));
  return camera;
}

SyntheticCamera::~SyntheticCamera() {
  if (state() == State::kStreaming) (void)Stop();
}

Nanos SyntheticCamera::QuantiseFrameDuration(Nanos requested) const {
  const Nanos line = config_.sensor.line_time_ns;
  const Nanos min_lines = settings_.height + config_.sensor.vblank_lines;
  const Nanos lines = std::clamp<Nanos>((requested + line / 2) / line, min_lines, kMaxFrameDuration / line);
  return lines * line;
}

Expected<Nanos> SyntheticCamera::SetFrameDuration(Nanos requested) {
  if (requested <= 0) return Error(Errc::kInvalidArgument, "frame duration must be > 0");
  const Nanos applied = QuantiseFrameDuration(requested);
  std::lock_guard lock(mutex_);
  frame_duration_ = applied;
  return applied;
}

Camera::State SyntheticCamera::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}
Nanos SyntheticCamera::epoch() const {
  std::lock_guard lock(mutex_);
  return epoch_;
}
Nanos SyntheticCamera::phase() const {
  std::lock_guard lock(mutex_);
  return phase_;
}
Nanos SyntheticCamera::frame_duration() const {
  std::lock_guard lock(mutex_);
  return frame_duration_;
}
std::uint64_t SyntheticCamera::dropped_frames() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

std::string SyntheticCamera::Describe() const {
  std::lock_guard lock(mutex_);
  char text[256];
  std::snprintf(text, sizeof(text),
                "synthetic %s camera %dx%d, %.3f fps (frame %lld ns = %lld lines of %lld ns)",
                config_.scene.kind == SceneConfig::Kind::kCharuco ? "charuco" : "speckle", settings_.width,
                settings_.height, static_cast<double>(kNanosPerSecond) / frame_duration_,
                static_cast<long long>(frame_duration_),
                static_cast<long long>(frame_duration_ / config_.sensor.line_time_ns),
                static_cast<long long>(config_.sensor.line_time_ns));
  return std::string(text) + (settings_.id.empty() ? "" : ", id " + settings_.id);
}

Status SyntheticCamera::Start() {
  std::lock_guard lock(mutex_);
  if (state_ != State::kConfigured)
    return Error(Errc::kWrongState, "synthetic camera: Start() while streaming");
  const Nanos now = MonotonicNow();
  if (config_.sensor.phase_ns) {
    phase_ = *config_.sensor.phase_ns;
  } else {
    std::random_device entropy;
    phase_ = std::uniform_int_distribution<Nanos>(0, frame_duration_ - 1)(entropy);
  }
  epoch_ = config_.sensor.epoch_ns.value_or(now);
  dropped_ = 0;
  queued_.clear();
  lent_.clear();
  free_buffers_.assign(static_cast<std::size_t>(config_.sensor.buffers), cv::Mat());
  stop_requested_ = false;
  state_ = State::kStreaming;
  sensor_ = std::thread([this, now] { SensorLoop(now); });
  return OkStatus();
}

Status SyntheticCamera::Stop() {
  {
    std::lock_guard lock(mutex_);
    if (state_ != State::kStreaming)
      return Error(Errc::kWrongState, "synthetic camera: Stop() while not streaming");
    stop_requested_ = true;
  }
  wake_.notify_all();
  sensor_.join();
  std::lock_guard lock(mutex_);
  queued_.clear();
  std::uint64_t counter = 0;
  (void)!read(event_fd_.get(), &counter, sizeof(counter));  // clear the readable state
  state_ = State::kConfigured;
  return OkStatus();
}

Status SyntheticCamera::DequeueFrames(std::vector<Frame>* out) {
  if (!out) return Error(Errc::kInvalidArgument, "DequeueFrames: null output");
  // Clear the eventfd before draining: a frame queued after the drain signals it again.
  std::uint64_t counter = 0;
  if (read(event_fd_.get(), &counter, sizeof(counter)) < 0 && errno != EAGAIN) {
    return SystemError("synthetic camera: reading eventfd", errno);
  }
  std::lock_guard lock(mutex_);
  for (auto& buffer : lent_) free_buffers_.push_back(std::move(buffer));
  lent_.clear();
  while (!queued_.empty()) {
    lent_.push_back(queued_.front().image);
    out->push_back(std::move(queued_.front()));
    queued_.pop_front();
  }
  return OkStatus();
}

void SyntheticCamera::SensorLoop(Nanos start_time) {
  std::mt19937_64 rng(config_.sensor.seed);
  Nanos next_nominal = 0;
  {
    std::lock_guard lock(mutex_);
    next_nominal = start_time + phase_;
  }
  // (sigma must be > 0 for the distribution; it is only drawn from when jitter_ns > 0)
  std::normal_distribution<double> jitter(0.0, std::max(1.0, static_cast<double>(config_.sensor.jitter_ns)));
  const Nanos exposure = settings_.exposure_us * kNanosPerMicro;
  std::uint64_t sequence = 0;
  Nanos last_timestamp = std::numeric_limits<Nanos>::min();
  for (;;) {
    Nanos duration = 0;
    {
      std::lock_guard lock(mutex_);
      duration = frame_duration_;
    }
    Nanos timestamp = next_nominal;
    if (config_.sensor.jitter_ns > 0) timestamp += static_cast<Nanos>(std::llround(jitter(rng)));
    timestamp = std::max(timestamp, last_timestamp + 1);
    last_timestamp = timestamp;

    // Wait for the end of the exposure, or for Stop().
    cv::Mat buffer;
    bool have_buffer = false;
    {
      std::unique_lock lock(mutex_);
      const auto deadline =
          std::chrono::steady_clock::time_point(std::chrono::nanoseconds(timestamp + exposure));
      if (wake_.wait_until(lock, deadline, [this] { return stop_requested_; })) return;
      if (!free_buffers_.empty()) {
        buffer = std::move(free_buffers_.back());
        free_buffers_.pop_back();
        have_buffer = true;
      } else if (!queued_.empty()) {
        // Pool exhausted: overwrite the oldest undelivered frame.
        buffer = std::move(queued_.front().image);
        queued_.pop_front();
        ++dropped_;
        have_buffer = true;
      } else {
        // Every buffer is still held by the consumer: the sensor has nowhere to write this frame.
        ++dropped_;
      }
    }
    if (have_buffer) {
      Frame frame;
      frame.metadata.sequence = sequence;
      frame.metadata.sensor_timestamp = timestamp;
      frame.metadata.exposure_us = settings_.exposure_us;
      frame.metadata.analogue_gain = settings_.analogue_gain;
      frame.metadata.frame_duration = duration;
      const Status rendered =
          source_->Render(timestamp - epoch_, config_.sensor.seed * 1'000'003ULL + sequence, &buffer);
      std::lock_guard lock(mutex_);
      if (rendered.ok()) {
        frame.image = std::move(buffer);
        queued_.push_back(std::move(frame));
      } else {
        ++dropped_;
        free_buffers_.push_back(std::move(buffer));
      }
    }
    const std::uint64_t one = 1;
    (void)!write(event_fd_.get(), &one, sizeof(one));
    ++sequence;
    next_nominal += duration;
    // A sensor that fell more than a frame behind skips the frames it could not deliver.
    const Nanos now = MonotonicNow();
    while (next_nominal + duration + exposure < now) {
      next_nominal += duration;
      ++sequence;
      std::lock_guard lock(mutex_);
      ++dropped_;
    }
  }
}

Expected<std::unique_ptr<Camera>> OpenSyntheticCamera(const CameraSettings& settings) {
  auto camera = SyntheticCamera::Create(settings);
  if (!camera.ok()) return std::move(camera).error().WithContext("synthetic camera");
  return std::unique_ptr<Camera>(std::move(*camera));
}

}  // namespace camrig
