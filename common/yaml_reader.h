// Reads YAML config files into plain structs with errors that name the file, the key path, the line
// and what was expected:  "rig.yaml:14: camera.exposure_us: expected an integer >= 1, got 'fast'".
// Unknown keys are errors too (a typo must not silently fall back to a default).
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/status.h"

namespace camrig {

class YamlNode {
 public:
  YamlNode(YAML::Node node, std::string path, std::shared_ptr<const std::string> file)
      : node_(std::move(node)), path_(std::move(path)), file_(std::move(file)) {}

  // "key.sub" path of this node from the document root ("" for the root).
  const std::string& path() const { return path_; }
  const std::string& file() const { return *file_; }
  const YAML::Node& raw() const { return node_; }

  bool Has(const std::string& key) const;
  bool IsMap() const { return node_.IsMap(); }
  bool IsSequence() const { return node_.IsSequence(); }

  // Child mapping or sequence element; a missing required child is an error naming its path.
  Expected<YamlNode> Child(const std::string& key) const;
  std::optional<YamlNode> OptionalChild(const std::string& key) const;
  Expected<std::vector<YamlNode>> Elements() const;  // this node as a sequence
  std::vector<std::string> Keys() const;

  // Required values.
  Status Get(const std::string& key, std::string* out) const;
  Status Get(const std::string& key, bool* out) const;
  Status Get(const std::string& key, double* out) const;
  Status Get(const std::string& key, std::int64_t* out) const;
  Status Get(const std::string& key, int* out) const;
  Status Get(const std::string& key, std::vector<double>* out) const;
  Status Get(const std::string& key, std::vector<std::string>* out) const;

  // Optional values: *out keeps its default when the key is absent.
  template <typename T>
  Status GetOptional(const std::string& key, T* out) const {
    if (!Has(key)) return OkStatus();
    return Get(key, out);
  }

  // Numeric range checks after reading; the error names the key.
  Status GetInRange(const std::string& key, double lo, double hi, double* out, bool required) const;
  Status GetInRange(const std::string& key, std::int64_t lo, std::int64_t hi, std::int64_t* out,
                    bool required) const;
  Status GetInRange(const std::string& key, int lo, int hi, int* out, bool required) const;

  // One of a fixed set of words, e.g. mode: still|burst|gate.
  Status GetChoice(const std::string& key, const std::vector<std::string>& choices, std::string* out,
                   bool required) const;

  // Rejects keys not in `known` (typos). Call once per mapping after reading it.
  Status CheckKnownKeys(std::initializer_list<const char*> known) const;

  // An error located at this node's key `key` (or the node itself when key is empty).
  Error ErrorAt(const std::string& key, const std::string& what) const;

 private:
  std::string ChildPath(const std::string& key) const;
  YAML::Node node_;
  std::string path_;
  std::shared_ptr<const std::string> file_;
};

// Parses a whole document; syntax errors name the file and line.
Expected<YamlNode> LoadYamlFile(const std::string& path);
Expected<YamlNode> LoadYamlString(const std::string& text, const std::string& name);

}  // namespace camrig
