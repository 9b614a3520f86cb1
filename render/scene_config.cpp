#include "render/scene_config.h"

#include <algorithm>
#include <filesystem>
#include <numbers>

#ifdef CAMRIG_WITH_BOARD
#include "render/charuco_texture.h"
#endif

namespace camrig {
namespace {

Status GetVector(const YamlNode& node, const std::string& key, std::size_t size, std::vector<double>* out) {
  CAMRIG_RETURN_IF_ERROR(node.Get(key, out));
  if (out->size() != size) {
    return node.ErrorAt(key,
                        "expected " + std::to_string(size) + " numbers, got " + std::to_string(out->size()));
  }
  return OkStatus();
}

Status GetRange(const YamlNode& node, const std::string& key, double lo, double hi, double* min,
                double* max) {
  if (!node.Has(key)) return OkStatus();
  std::vector<double> v;
  CAMRIG_RETURN_IF_ERROR(GetVector(node, key, 2, &v));
  if (!(v[0] >= lo && v[1] <= hi && v[0] <= v[1])) {
    return node.ErrorAt(
        key, "expected [min, max] with " + std::to_string(lo) + " <= min <= max <= " + std::to_string(hi));
  }
  *min = v[0];
  *max = v[1];
  return OkStatus();
}

Status ParseSpeckle(const YamlNode& node, SpeckleSpec* spec) {
  CAMRIG_RETURN_IF_ERROR(node.CheckKnownKeys(
      {"seed", "density_per_mm2", "dot_radius_mm", "intensity", "base_intensity", "region_mm"}));
  std::int64_t seed = static_cast<std::int64_t>(spec->seed);
  CAMRIG_RETURN_IF_ERROR(
      node.GetInRange("seed", std::int64_t{0}, std::numeric_limits<std::int64_t>::max(), &seed, false));
  spec->seed = static_cast<std::uint64_t>(seed);
  CAMRIG_RETURN_IF_ERROR(node.GetInRange("density_per_mm2", 1e-6, 1e3, &spec->density_per_mm2, false));
  CAMRIG_RETURN_IF_ERROR(
      GetRange(node, "dot_radius_mm", 1e-4, 1e3, &spec->min_radius_mm, &spec->max_radius_mm));
  if (!(spec->min_radius_mm > 0)) return node.ErrorAt("dot_radius_mm", "radii must be > 0");
  double lo = spec->min_intensity, hi = spec->max_intensity, base = spec->base_intensity;
  CAMRIG_RETURN_IF_ERROR(GetRange(node, "intensity", 0, 1, &lo, &hi));
  CAMRIG_RETURN_IF_ERROR(node.GetInRange("base_intensity", 0.0, 1.0, &base, false));
  spec->min_intensity = static_cast<float>(lo);
  spec->max_intensity = static_cast<float>(hi);
  spec->base_intensity = static_cast<float>(base);
  if (node.Has("region_mm")) {
    std::vector<double> r;
    CAMRIG_RETURN_IF_ERROR(GetVector(node, "region_mm", 4, &r));
    if (!(r[2] > r[0] && r[3] > r[1]))
      return node.ErrorAt("region_mm", "expected [x0, y0, x1, y1] with x1 > x0, y1 > y0");
    spec->region_mm = {r[0], r[1], r[2], r[3]};
  }
  const double count = spec->density_per_mm2 * spec->region_mm.width() * spec->region_mm.height();
  if (count > 5e7) {
    return node.ErrorAt("density_per_mm2",
                        "region and density give " + std::to_string(count) + " dots (limit 5e7)");
  }
  return OkStatus();
}

Status ParseDisplacement(const YamlNode& node, DisplacementField* motion) {
  CAMRIG_RETURN_IF_ERROR(node.CheckKnownKeys({"translation_mm_per_s", "offset_mm", "shear_band"}));
  std::vector<double> velocity{0, 0}, offset{0, 0};
  if (node.Has("translation_mm_per_s"))
    CAMRIG_RETURN_IF_ERROR(GetVector(node, "translation_mm_per_s", 2, &velocity));
  if (node.Has("offset_mm")) CAMRIG_RETURN_IF_ERROR(GetVector(node, "offset_mm", 2, &offset));
  *motion = DisplacementField::Translation({velocity[0], velocity[1]}, {offset[0], offset[1]});
  if (auto band_node = node.OptionalChild("shear_band")) {
    CAMRIG_RETURN_IF_ERROR(
        band_node->CheckKnownKeys({"point_mm", "angle_deg", "width_mm", "slip_mm_per_s", "slip_mm"}));
    ShearBand band;
    std::vector<double> point;
    CAMRIG_RETURN_IF_ERROR(GetVector(*band_node, "point_mm", 2, &point));
    band.point_mm = {point[0], point[1]};
    CAMRIG_RETURN_IF_ERROR(band_node->GetInRange("angle_deg", -360.0, 360.0, &band.angle_deg, true));
    CAMRIG_RETURN_IF_ERROR(band_node->GetInRange("width_mm", 1e-6, 1e6, &band.width_mm, true));
    CAMRIG_RETURN_IF_ERROR(band_node->GetInRange("slip_mm_per_s", -1e6, 1e6, &band.slip_mm_per_s, false));
    CAMRIG_RETURN_IF_ERROR(band_node->GetInRange("slip_mm", -1e6, 1e6, &band.slip_mm, false));
    motion->WithShearBand(band);
  }
  return OkStatus();
}

Status ParseIntrinsics(const YamlNode& node, CameraIntrinsics* camera) {
  CAMRIG_RETURN_IF_ERROR(node.CheckKnownKeys({"fx", "fy", "cx", "cy", "distortion"}));
  CAMRIG_RETURN_IF_ERROR(node.GetInRange("fx", 1.0, 1e6, &camera->fx, false));
  CAMRIG_RETURN_IF_ERROR(node.GetInRange("fy", 1.0, 1e6, &camera->fy, false));
  CAMRIG_RETURN_IF_ERROR(node.GetInRange("cx", -1e5, 1e5, &camera->cx, false));
  CAMRIG_RETURN_IF_ERROR(node.GetInRange("cy", -1e5, 1e5, &camera->cy, false));
  if (node.Has("distortion")) {
    std::vector<double> d;
    CAMRIG_RETURN_IF_ERROR(GetVector(node, "distortion", 5, &d));
    std::copy(d.begin(), d.end(), camera->distortion.begin());
  }
  return OkStatus();
}

Status ParsePose(const YamlNode& node, Rigid3d* cam_from_world) {
  CAMRIG_RETURN_IF_ERROR(node.CheckKnownKeys({"position_mm", "look_at_mm", "rvec", "tvec_mm"}));
  const bool look_at = node.Has("position_mm") || node.Has("look_at_mm");
  const bool opencv = node.Has("rvec") || node.Has("tvec_mm");
  if (look_at == opencv) {
    return node.ErrorAt("", "expected either position_mm + look_at_mm or rvec + tvec_mm");
  }
  std::vector<double> a, b;
  if (look_at) {
    CAMRIG_RETURN_IF_ERROR(GetVector(node, "position_mm", 3, &a));
    CAMRIG_RETURN_IF_ERROR(GetVector(node, "look_at_mm", 3, &b));
    const Eigen::Vector3d position(a[0], a[1], a[2]), target(b[0], b[1], b[2]);
    if (!(position.z() > 0)) return node.ErrorAt("position_mm", "the camera must be above the plane (z > 0)");
    if ((target - position).norm() < 1e-9) return node.ErrorAt("look_at_mm", "must differ from position_mm");
    *cam_from_world = LookAtPlane(position, target);
  } else {
    CAMRIG_RETURN_IF_ERROR(GetVector(node, "rvec", 3, &a));
    CAMRIG_RETURN_IF_ERROR(GetVector(node, "tvec_mm", 3, &b));
    *cam_from_world = Rigid3d::FromRodrigues({a[0], a[1], a[2]}, {b[0], b[1], b[2]});
  }
  return OkStatus();
}

}  // namespace

CameraIntrinsics DefaultPiCameraV2(int width, int height) {
  CameraIntrinsics camera;
  camera.width = width;
  camera.height = height;
  camera.fx = camera.fy = 3.04 / 1.12e-3 * width / 3280.0;
  camera.cx = 0.5 * (width - 1);
  camera.cy = 0.5 * (height - 1);
  return camera;
}

Status ParseSceneConfig(const YamlNode& section, int width, int height, SceneConfig* out) {
  SceneConfig config;
  config.camera = DefaultPiCameraV2(width, height);
  if (!section.raw().IsDefined() || section.raw().IsNull()) {
    *out = config;
    return OkStatus();
  }
  if (!section.IsMap()) return section.ErrorAt("", "expected a mapping");
  std::string scene = "speckle";
  CAMRIG_RETURN_IF_ERROR(section.GetChoice("scene", {"speckle", "charuco"}, &scene, false));
  config.kind = scene == "charuco" ? SceneConfig::Kind::kCharuco : SceneConfig::Kind::kSpeckle;
  if (config.kind == SceneConfig::Kind::kCharuco) {
#ifdef CAMRIG_WITH_BOARD
    std::string board_path;
    CAMRIG_RETURN_IF_ERROR(section.Get("board", &board_path));
    std::filesystem::path path(board_path);
    if (path.is_relative()) path = std::filesystem::path(section.file()).parent_path() / path;
    auto board = ReadBoardYaml(path.string());
    if (!board.ok()) return section.ErrorAt("board", board.error().message());
    config.board = *board;
    CAMRIG_RETURN_IF_ERROR(section.GetInRange("board_margin_mm", 0.0, 1e4, &config.board_margin_mm, false));
#else
    return section.ErrorAt("scene", "this build has no ChArUco board support (board/ was not built)");
#endif
  } else {
    for (const char* key : {"board", "board_margin_mm"}) {
      if (section.Has(key)) return section.ErrorAt(key, "only for scene: charuco");
    }
  }
  if (auto speckle = section.OptionalChild("speckle")) {
    if (config.kind != SceneConfig::Kind::kSpeckle)
      return section.ErrorAt("speckle", "only for scene: speckle");
    CAMRIG_RETURN_IF_ERROR(ParseSpeckle(*speckle, &config.speckle));
  }
  if (auto displacement = section.OptionalChild("displacement")) {
    if (config.kind != SceneConfig::Kind::kSpeckle) {
      return section.ErrorAt("displacement", "only for scene: speckle (the board is static)");
    }
    CAMRIG_RETURN_IF_ERROR(ParseDisplacement(*displacement, &config.motion));
  }
  if (auto intrinsics = section.OptionalChild("intrinsics")) {
    CAMRIG_RETURN_IF_ERROR(ParseIntrinsics(*intrinsics, &config.camera));
  }
  if (auto pose = section.OptionalChild("pose")) {
    Rigid3d cam_from_world;
    CAMRIG_RETURN_IF_ERROR(ParsePose(*pose, &cam_from_world));
    config.cam_from_world = cam_from_world;
  }
  CAMRIG_RETURN_IF_ERROR(section.GetInRange("noise_sigma", 0.0, 1.0, &config.render.noise_sigma, false));
  CAMRIG_RETURN_IF_ERROR(section.GetInRange("blur_sigma_px", 0.0, 50.0, &config.render.blur_sigma_px, false));
  double background = config.render.background;
  CAMRIG_RETURN_IF_ERROR(section.GetInRange("background", 0.0, 1.0, &background, false));
  config.render.background = static_cast<float>(background);
  std::string bit_depth = "8";
  CAMRIG_RETURN_IF_ERROR(section.GetChoice("bit_depth", {"8", "16"}, &bit_depth, false));
  config.render.bit_depth = bit_depth == "8" ? 8 : 16;
  *out = config;
  return OkStatus();
}

Expected<Scene> BuildScene(const SceneConfig& config) {
  Scene scene;
  scene.camera = config.camera;
  if (config.kind == SceneConfig::Kind::kSpeckle) {
    CAMRIG_ASSIGN_OR_RETURN(SpeckleTexture speckle, SpeckleTexture::Create(config.speckle));
    scene.speckle = std::make_shared<const SpeckleTexture>(std::move(speckle));
    if (config.motion.IsIdentity()) {
      scene.texture = scene.speckle;
    } else {
      scene.texture = std::make_shared<const DisplacedTexture>(scene.speckle, config.motion);
    }
  } else {
#ifdef CAMRIG_WITH_BOARD
    CAMRIG_ASSIGN_OR_RETURN(CharucoBoard board, CharucoBoard::Create(config.board));
    const double margin = config.board_margin_mm >= 0 ? config.board_margin_mm : config.board.square_mm;
    scene.texture = std::make_shared<const CharucoTexture>(std::move(board), margin);
#else
    return Error(Errc::kInvalidArgument, "this build has no ChArUco board support");
#endif
  }
  if (config.cam_from_world) {
    scene.cam_from_world = *config.cam_from_world;
  } else {
    // Straight down onto the texture's centre, from where its bounds just fit the image (5 % spare).
    const PlaneRect b = scene.texture->Bounds();
    const CameraIntrinsics& c = config.camera;
    const double distance =
        1.05 * std::max(0.5 * b.width() * c.fx / (0.5 * c.width), 0.5 * b.height() * c.fy / (0.5 * c.height));
    const Eigen::Vector3d centre(0.5 * (b.x0 + b.x1), 0.5 * (b.y0 + b.y1), 0);
    scene.cam_from_world = LookAtPlane(centre + Eigen::Vector3d(0, 0, distance), centre);
  }
  return scene;
}

}  // namespace camrig
