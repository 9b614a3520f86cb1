// The truth path: what a camera with a known model and pose sees of a PlaneTexture, pixel by pixel.
// Each pixel's value is the average of the texture over the pixel's footprint, by NxN stratified
// supersampling (one subsample per sub-cell of an NxN grid, placed so that all N^2 x and y offsets
// differ: edges are resolved to 1/N^2 px); each subsample's ray is
// undistorted exactly (PixelToNormalized, Gauss–Newton) and intersected with the plane z = 0.
// Then optional Gaussian blur (optics), grey-level noise and quantisation to 8 or 16 bits.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

#include "common/status.h"
#include "geometry/camera_model.h"
#include "render/plane_texture.h"

namespace camrig {

struct RenderOptions {
  int supersample = 8;       // N: N x N subsamples per pixel, in [1, 64]
  float background = 0.0f;   // where a ray misses the plane or the texture, in [0, 1]
  double blur_sigma_px = 0;  // Gaussian optical blur applied to the pixel-integrated image; 0 = none
  double noise_sigma = 0;    // Gaussian grey-level noise, fraction of full scale (paper: 0.004)
  int bit_depth = 8;         // 8 (CV_8UC1) or 16 (CV_16UC1)
  std::uint64_t seed = 1;    // noise seed: same seed, same image
};

Status ValidateRenderOptions(const RenderOptions& options);
Status ValidateIntrinsics(const CameraIntrinsics& camera);

// Pixel-integrated irradiance in [0, 1] (CV_32FC1, camera.height x camera.width), before blur and
// noise. Runs on all cores.
Expected<cv::Mat> RenderIrradiance(const CameraIntrinsics& camera, const Rigid3d& cam_from_world,
                                   const PlaneTexture& texture, double t_s, const RenderOptions& options);

// Blur, noise (seeded by options.seed) and quantisation of an irradiance image.
Expected<cv::Mat> FinishImage(const cv::Mat& irradiance, const RenderOptions& options);

// RenderIrradiance + FinishImage.
Expected<cv::Mat> RenderExact(const CameraIntrinsics& camera, const Rigid3d& cam_from_world,
                              const PlaneTexture& texture, double t_s, const RenderOptions& options);

}  // namespace camrig
