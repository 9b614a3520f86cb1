// The scene a synthetic camera sees, from the scene keys of a node config's `camera.synthetic:` section
// (the full section, with the sensor-timing keys, is documented in camera/synthetic_camera.h):
//
//   scene: speckle            # speckle | charuco
//   board: board.yaml         # charuco only: board file (board/charuco_board.h ReadBoardYaml), relative
//                             #   to the directory of the config file; the board lies at the world origin
//   board_margin_mm: 20       # charuco only: white paper around the board (default: one square)
//   speckle:                  # speckle only; every key optional
//     seed: 1                 #   dot positions, radii and intensities
//     density_per_mm2: 2.0
//     dot_radius_mm: [0.15, 0.35]   # [min, max], radius = 2 sigma of the Gaussian dot
//     intensity: [0.6, 1.0]         # [min, max] peak intensity of a dot
//     base_intensity: 0.0           # between the dots
//     region_mm: [0, 0, 300, 200]   # [x0, y0, x1, y1]: where the sand is (reference configuration)
//   displacement:             # optional: how the speckle moves (render/displacement_field.h)
//     translation_mm_per_s: [0.5, 0.0]
//     offset_mm: [0, 0]               # translation at t = 0
//     shear_band: {point_mm: [150, 100], angle_deg: 30, width_mm: 10, slip_mm_per_s: 0.2, slip_mm: 0}
//   intrinsics: {fx: 1357, fy: 1357, cx: 819.5, cy: 615.5, distortion: [0.1, -0.2, 0, 0, 0.05]}
//                             # every key optional; default: a Pi camera v2 (IMX219, 3.04 mm lens,
//                             #   1.12 um pixels) scaled to the configured width, centred, no distortion
//   pose: {position_mm: [75, 50, 400], look_at_mm: [75, 50, 0]}   # or {rvec: [..], tvec_mm: [..]}
//                             #   (cam_from_world, OpenCV convention); default: straight down onto the
//                             #   centre of the texture from where it just fills the image
//   noise_sigma: 0.004        # grey-level noise, fraction of full scale (paper: 0.4 %)
//   blur_sigma_px: 0          # Gaussian optical blur
//   background: 0.0           # intensity where no texture is seen
//   bit_depth: 8              # 8 | 16
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "common/status.h"
#include "common/yaml_reader.h"
#include "geometry/camera_model.h"
#include "render/displacement_field.h"
#include "render/plane_texture.h"
#include "render/speckle_texture.h"
#include "render/streaming_renderer.h"
#ifdef CAMRIG_WITH_BOARD
#include "board/charuco_board.h"
#endif

namespace camrig {

struct SceneConfig {
  enum class Kind { kSpeckle, kCharuco };
  Kind kind = Kind::kSpeckle;
  SpeckleSpec speckle;
  DisplacementField motion;
#ifdef CAMRIG_WITH_BOARD
  CharucoBoardSpec board;
#endif
  double board_margin_mm = -1;  // < 0: one square
  CameraIntrinsics camera;
  std::optional<Rigid3d> cam_from_world;  // nullopt: default framing of the texture
  StreamingOptions render;                // background, blur, noise, bit depth
};

// The Pi camera v2 (IMX219: 3.04 mm lens, 1.12 um pixels, 3280 px wide) scaled to width x height.
CameraIntrinsics DefaultPiCameraV2(int width, int height);

// Parses the scene keys of `section` (a mapping; an undefined node means all defaults) for an image of
// width x height. Errors name the file, line and key. Unknown keys inside the scene's subsections are
// errors; the section's own top-level keys are checked by the caller, which shares the section.
Status ParseSceneConfig(const YamlNode& section, int width, int height, SceneConfig* out);

struct Scene {
  std::shared_ptr<const PlaneTexture> texture;    // what the camera sees (moving if motion is set)
  std::shared_ptr<const SpeckleTexture> speckle;  // the speckle scene's reference texture (truth), or null
  CameraIntrinsics camera;
  Rigid3d cam_from_world;
};

Expected<Scene> BuildScene(const SceneConfig& config);

}  // namespace camrig
