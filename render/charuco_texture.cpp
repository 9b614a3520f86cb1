#include "render/charuco_texture.h"

namespace camrig {

std::optional<float> CharucoTexture::IntensityAt(double x_mm, double y_mm, double /*t_s*/) const {
  if (!Bounds().Contains(x_mm, y_mm)) return std::nullopt;
  return board_.IntensityAt(x_mm, y_mm);
}

std::vector<ProjectedCorner> ProjectBoardCorners(const CharucoBoard& board, const CameraIntrinsics& camera,
                                                 const Rigid3d& cam_from_world, double border_px) {
  std::vector<ProjectedCorner> out;
  const auto& corners = board.CornersWorld();
  for (std::size_t id = 0; id < corners.size(); ++id) {
    const auto pixel = ProjectToPixel(camera, cam_from_world * corners[id]);
    if (!pixel) continue;
    if (pixel->x() < border_px || pixel->y() < border_px || pixel->x() > camera.width - 1 - border_px ||
        pixel->y() > camera.height - 1 - border_px) {
      continue;
    }
    out.push_back({static_cast<int>(id), *pixel});
  }
  return out;
}

}  // namespace camrig
