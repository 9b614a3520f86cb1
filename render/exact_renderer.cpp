#include "render/exact_renderer.h"

#include <cmath>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace camrig {

Status ValidateRenderOptions(const RenderOptions& options) {
  if (options.supersample < 1 || options.supersample > 64) {
    return Error(Errc::kInvalidArgument,
                 "supersample must be in [1, 64], got " + std::to_string(options.supersample));
  }
  if (!(options.background >= 0.0f && options.background <= 1.0f)) {
    return Error(Errc::kInvalidArgument, "background must be in [0, 1]");
  }
  if (!(options.blur_sigma_px >= 0 && options.blur_sigma_px <= 50)) {
    return Error(Errc::kInvalidArgument, "blur sigma must be in [0, 50] px");
  }
  if (!(options.noise_sigma >= 0 && options.noise_sigma <= 1)) {
    return Error(Errc::kInvalidArgument, "noise sigma must be in [0, 1] (fraction of full scale)");
  }
  if (options.bit_depth != 8 && options.bit_depth != 16) {
    return Error(Errc::kInvalidArgument,
                 "bit depth must be 8 or 16, got " + std::to_string(options.bit_depth));
  }
  return OkStatus();
}

Status ValidateIntrinsics(const CameraIntrinsics& camera) {
  if (camera.width < 1 || camera.height < 1 || camera.width > 20000 || camera.height > 20000) {
    return Error(Errc::kInvalidArgument, "image size " + std::to_string(camera.width) + "x" +
                                             std::to_string(camera.height) + " out of range");
  }
  if (!(camera.fx > 0 && camera.fy > 0)) return Error(Errc::kInvalidArgument, "fx and fy must be > 0");
  if (!std::isfinite(camera.cx) || !std::isfinite(camera.cy)) {
    return Error(Errc::kInvalidArgument, "cx and cy must be finite");
  }
  for (double d : camera.distortion) {
    if (!std::isfinite(d)) return Error(Errc::kInvalidArgument, "distortion coefficients must be finite");
  }
  return OkStatus();
}

Expected<cv::Mat> RenderIrradiance(const CameraIntrinsics& camera, const Rigid3d& cam_from_world,
                                   const PlaneTexture& texture, double t_s, const RenderOptions& options) {
  CAMRIG_RETURN_IF_ERROR(ValidateRenderOptions(options));
  CAMRIG_RETURN_IF_ERROR(ValidateIntrinsics(camera));
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d origin = world_from_cam.translation;
  const Eigen::Matrix3d rotation = world_from_cam.rotation;
  // N-rooks stratification: one subsample in each of the NxN sub-cells, shifted inside its cell so that
  // all N^2 subsamples have distinct x and distinct y offsets. A near-axis-aligned edge is then resolved
  // to 1/N^2 of a pixel instead of the 1/N of a regular grid, at the same cost.
  const int n = options.supersample;
  std::vector<Eigen::Vector2d> offsets;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      offsets.emplace_back((i * n + j + 0.5) / (n * n) - 0.5, (j * n + i + 0.5) / (n * n) - 0.5);
    }
  }
  const double weight = 1.0 / (n * n);

  cv::Mat out(camera.height, camera.width, CV_32FC1);
  cv::parallel_for_(cv::Range(0, camera.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      float* row = out.ptr<float>(v);
      for (int u = 0; u < camera.width; ++u) {
        double sum = 0;
        for (const Eigen::Vector2d& offset : offsets) {
          double value = options.background;
          const auto ray = PixelToNormalized(camera, {u + offset.x(), v + offset.y()});
          if (ray) {
            const Eigen::Vector3d direction = rotation * Eigen::Vector3d(ray->x(), ray->y(), 1.0);
            const double s = std::abs(direction.z()) > 1e-12 ? -origin.z() / direction.z() : -1.0;
            if (s > 0) {
              const auto intensity =
                  texture.IntensityAt(origin.x() + s * direction.x(), origin.y() + s * direction.y(), t_s);
              if (intensity) value = *intensity;
            }
          }
          sum += value;
        }
        row[u] = static_cast<float>(sum * weight);
      }
    }
  });
  return out;
}

Expected<cv::Mat> FinishImage(const cv::Mat& irradiance, const RenderOptions& options) {
  CAMRIG_RETURN_IF_ERROR(ValidateRenderOptions(options));
  if (irradiance.type() != CV_32FC1 || irradiance.empty()) {
    return Error(Errc::kInvalidArgument, "FinishImage needs a non-empty CV_32FC1 irradiance image");
  }
  cv::Mat image = irradiance.clone();
  try {
    if (options.blur_sigma_px > 0) {
      cv::GaussianBlur(image, image, cv::Size(0, 0), options.blur_sigma_px, options.blur_sigma_px,
                       cv::BORDER_REFLECT);
    }
    if (options.noise_sigma > 0) {
      cv::Mat noise(image.size(), CV_32FC1);
      cv::RNG rng(options.seed);
      rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
      image += noise;
    }
    const double full_scale = options.bit_depth == 8 ? 255.0 : 65535.0;
    cv::Mat quantised;
    // convertTo rounds to nearest and saturates to [0, full scale].
    image.convertTo(quantised, options.bit_depth == 8 ? CV_8UC1 : CV_16UC1, full_scale);
    return quantised;
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal, std::string("OpenCV: ") + e.what());
  }
}

Expected<cv::Mat> RenderExact(const CameraIntrinsics& camera, const Rigid3d& cam_from_world,
                              const PlaneTexture& texture, double t_s, const RenderOptions& options) {
  CAMRIG_ASSIGN_OR_RETURN(cv::Mat irradiance,
                          RenderIrradiance(camera, cam_from_world, texture, t_s, options));
  return FinishImage(irradiance, options);
}

}  // namespace camrig
