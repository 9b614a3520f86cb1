// The ChArUco calibration board (board/charuco_board.h) as a texture on the plane z = 0, and the truth
// the calibration tests compare with: where the board's inner corners project in a camera.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "board/charuco_board.h"
#include "geometry/camera_model.h"
#include "render/plane_texture.h"

namespace camrig {

class CharucoTexture final : public PlaneTexture {
 public:
  // The board plus a white margin of margin_mm around it (the paper of the print); beyond: background.
  CharucoTexture(CharucoBoard board, double margin_mm) : board_(std::move(board)), margin_mm_(margin_mm) {}

  std::optional<float> IntensityAt(double x_mm, double y_mm, double t_s) const override;
  PlaneRect Bounds() const override {
    return {-margin_mm_, -margin_mm_, board_.width_mm() + margin_mm_, board_.height_mm() + margin_mm_};
  }
  const CharucoBoard& board() const { return board_; }

 private:
  CharucoBoard board_;
  double margin_mm_;
};

struct ProjectedCorner {
  int id;                 // OpenCV ChArUco corner id
  Eigen::Vector2d pixel;  // exact projection (distortion included), top-left pixel centre = (0, 0)
};

// The board's inner corners that project inside the image ([0, width-1] x [0, height-1] shrunk by
// border_px), in id order.
std::vector<ProjectedCorner> ProjectBoardCorners(const CharucoBoard& board, const CameraIntrinsics& camera,
                                                 const Rigid3d& cam_from_world, double border_px = 0);

}  // namespace camrig
