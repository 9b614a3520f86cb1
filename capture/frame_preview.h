// Aiming and focusing aids computed from a copy of the latest frame (GET /preview.jpg, GET /focus).
// The poll loop only makes the copy (MakePreviewFrame: one downscale to at most kPreviewMaxWidth);
// encoding and the sharpness figures run on the HTTP thread.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "camera/camera.h"
#include "common/status.h"

namespace camrig {

struct PreviewFrame {
  cv::Mat image;  // CV_8UC1, at most kPreviewMaxWidth wide
  FrameMetadata metadata;
  int full_width = 0;
  int full_height = 0;
  double saturated_fraction = 0;  // of the full-resolution pixels at the top code value
  double mean_level = 0;          // 0..1 of full scale
};

// The frame's copy for previews: 16-bit grey is scaled to 8 bits; area-averaged when wider than
// `max_width`. Saturation is counted on the full-resolution frame before the downscale.
PreviewFrame MakePreviewFrame(const Frame& frame, int max_width);

// JPEG of `frame` scaled to `width` (never upscaled); with `overlay`, saturated pixels are painted
// and exposure, gain and the saturated fraction are printed into the image.
Expected<std::vector<unsigned char>> EncodePreviewJpeg(const PreviewFrame& frame, int width, bool overlay);

// Sharpness as the variance of the Laplacian (3x3 aperture) of the 8-bit image, over the frame
// and per tile (row-major, tiles x tiles). Larger is sharper; compare only numbers of the same
// scene, camera and preview size.
struct FocusFigures {
  double frame = 0;
  int tiles = 0;
  std::vector<double> tile_values;
};
FocusFigures ComputeFocus(const cv::Mat& image8, int tiles);

}  // namespace camrig
