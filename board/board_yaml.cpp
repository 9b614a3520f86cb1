#include <yaml-cpp/yaml.h>

#include <algorithm>

#include "board/charuco_board.h"
#include "common/atomic_file.h"
#include "common/yaml_reader.h"

namespace camrig {

Expected<CharucoBoardSpec> ReadBoardYaml(const std::string& path) {
  CAMRIG_ASSIGN_OR_RETURN(const YamlNode root, LoadYamlFile(path));
  if (!root.IsMap()) return root.ErrorAt("", "expected a mapping with the board's keys");
  CAMRIG_RETURN_IF_ERROR(root.CheckKnownKeys(
      {"squares_x", "squares_y", "square_mm", "marker_mm", "dictionary", "legacy_pattern"}));
  CharucoBoardSpec spec;
  CAMRIG_RETURN_IF_ERROR(root.GetInRange("squares_x", 2, 1000, &spec.squares_x, true));
  CAMRIG_RETURN_IF_ERROR(root.GetInRange("squares_y", 2, 1000, &spec.squares_y, true));
  CAMRIG_RETURN_IF_ERROR(root.GetInRange("square_mm", 1e-3, 1e4, &spec.square_mm, true));
  CAMRIG_RETURN_IF_ERROR(root.GetInRange("marker_mm", 1e-3, 1e4, &spec.marker_mm, true));
  if (!(spec.marker_mm < spec.square_mm)) {
    return root.ErrorAt("marker_mm",
                        "must be smaller than square_mm (" + std::to_string(spec.square_mm) + ")");
  }
  CAMRIG_RETURN_IF_ERROR(root.GetChoice("dictionary", KnownDictionaryNames(), &spec.dictionary, true));
  CAMRIG_RETURN_IF_ERROR(root.GetOptional("legacy_pattern", &spec.legacy_pattern));
  // Remaining checks (enough markers in the dictionary) are the board's own.
  auto board = CharucoBoard::Create(spec);
  if (!board.ok()) return root.ErrorAt("", board.error().message());
  return spec;
}

Status WriteBoardYaml(const std::string& path, const CharucoBoardSpec& spec) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "squares_x" << YAML::Value << spec.squares_x;
  out << YAML::Key << "squares_y" << YAML::Value << spec.squares_y;
  out << YAML::Key << "square_mm" << YAML::Value << spec.square_mm;
  out << YAML::Key << "marker_mm" << YAML::Value << spec.marker_mm;
  out << YAML::Key << "dictionary" << YAML::Value << spec.dictionary;
  out << YAML::Key << "legacy_pattern" << YAML::Value << spec.legacy_pattern;
  out << YAML::EndMap;
  std::string text = "# camrig ChArUco board (measure the printed square pitch with calipers: square_mm)\n";
  text += out.c_str();
  text += "\n";
  auto status = WriteFileAtomic(path, text);
  if (!status.ok()) return std::move(status).error().WithContext("writing board " + path);
  return OkStatus();
}

}  // namespace camrig
