#include "calib/provenance.h"

#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <ctime>

#ifndef CAMRIG_VERSION
#define CAMRIG_VERSION "unknown"
#endif

namespace camrig::calib {

Provenance NewProvenance(const std::string& command, const CharucoBoardSpec& board) {
  Provenance provenance;
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char date[32];
  std::strftime(date, sizeof(date), "%Y-%m-%dT%H:%M:%SZ", &utc);
  provenance.created_utc = date;
  provenance.camrig_version = CAMRIG_VERSION;
  provenance.command = command;
  char text[256];
  std::snprintf(text, sizeof(text), "%d x %d squares, square %g mm, marker %g mm, %s%s", board.squares_x,
                board.squares_y, board.square_mm, board.marker_mm, board.dictionary.c_str(),
                board.legacy_pattern ? ", legacy pattern" : "");
  provenance.board = text;
  return provenance;
}

std::string ProvenanceYaml(const Provenance& provenance) {
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "provenance" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "created_utc" << YAML::Value << provenance.created_utc;
  out << YAML::Key << "camrig_version" << YAML::Value << provenance.camrig_version;
  out << YAML::Key << "command" << YAML::Value << provenance.command;
  out << YAML::Key << "board" << YAML::Value << provenance.board;
  out << YAML::Key << "inputs" << YAML::Value << YAML::BeginSeq;
  for (const auto& input : provenance.inputs) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "path" << YAML::Value << input.path << YAML::Key
        << "sha256" << YAML::Value << input.sha256 << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "options" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, value] : provenance.options) out << YAML::Key << name << YAML::Value << value;
  out << YAML::EndMap << YAML::EndMap << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

Expected<Provenance> ReadProvenance(const YamlNode& node) {
  if (!node.IsMap()) return node.ErrorAt("", "expected a mapping");
  CAMRIG_RETURN_IF_ERROR(
      node.CheckKnownKeys({"created_utc", "camrig_version", "command", "board", "inputs", "options"}));
  Provenance provenance;
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("created_utc", &provenance.created_utc));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("camrig_version", &provenance.camrig_version));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("command", &provenance.command));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("board", &provenance.board));
  if (auto inputs = node.OptionalChild("inputs")) {
    CAMRIG_ASSIGN_OR_RETURN(const std::vector<YamlNode> elements, inputs->Elements());
    for (const auto& element : elements) {
      CAMRIG_RETURN_IF_ERROR(element.CheckKnownKeys({"path", "sha256"}));
      Provenance::Input input;
      CAMRIG_RETURN_IF_ERROR(element.Get("path", &input.path));
      CAMRIG_RETURN_IF_ERROR(element.GetOptional("sha256", &input.sha256));
      provenance.inputs.push_back(std::move(input));
    }
  }
  if (auto options = node.OptionalChild("options")) {
    if (!options->IsMap()) return options->ErrorAt("", "expected a mapping of option: value");
    for (const std::string& key : options->Keys()) {
      std::string value;
      CAMRIG_RETURN_IF_ERROR(options->Get(key, &value));
      provenance.options.emplace_back(key, value);
    }
  }
  return provenance;
}

}  // namespace camrig::calib
