#include "common/yaml_reader.h"

#include <algorithm>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

namespace camrig {
namespace {

std::string Describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  return "an unknown node";
}

std::string LinePrefix(const std::string& file, const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  if (mark.line >= 0) return file + ":" + std::to_string(mark.line + 1);
  return file;
}

template <typename T>
std::optional<T> ConvertScalar(const YAML::Node& node) {
  if (!node.IsScalar()) return std::nullopt;
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    return std::nullopt;
  }
}

}  // namespace

std::string YamlNode::ChildPath(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

Error YamlNode::ErrorAt(const std::string& key, const std::string& what) const {
  YAML::Node located = node_;
  if (!key.empty() && node_.IsMap() && node_[key].IsDefined()) located = node_[key];
  const std::string where =
      key.empty() ? (path_.empty() ? std::string("(document)") : path_) : ChildPath(key);
  return Error(Errc::kInvalidArgument, LinePrefix(*file_, located) + ": " + where + ": " + what);
}

bool YamlNode::Has(const std::string& key) const {
  return node_.IsMap() && node_[key].IsDefined() && !node_[key].IsNull();
}

Expected<YamlNode> YamlNode::Child(const std::string& key) const {
  if (!node_.IsMap()) return ErrorAt("", "expected a mapping, got " + Describe(node_));
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  return YamlNode(node_[key], ChildPath(key), file_);
}

std::optional<YamlNode> YamlNode::OptionalChild(const std::string& key) const {
  if (!Has(key)) return std::nullopt;
  return YamlNode(node_[key], ChildPath(key), file_);
}

Expected<std::vector<YamlNode>> YamlNode::Elements() const {
  if (!node_.IsSequence()) return ErrorAt("", "expected a list, got " + Describe(node_));
  std::vector<YamlNode> out;
  for (std::size_t i = 0; i < node_.size(); ++i) {
    out.emplace_back(node_[i], path_ + "[" + std::to_string(i) + "]", file_);
  }
  return out;
}

std::vector<std::string> YamlNode::Keys() const {
  std::vector<std::string> keys;
  if (!node_.IsMap()) return keys;
  for (const auto& kv : node_) keys.push_back(kv.first.Scalar());
  return keys;
}

Status YamlNode::Get(const std::string& key, std::string* out) const {
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const YAML::Node v = node_[key];
  if (!v.IsScalar()) return ErrorAt(key, "expected a string, got " + Describe(v));
  *out = v.Scalar();
  return OkStatus();
}

Status YamlNode::Get(const std::string& key, bool* out) const {
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const auto v = ConvertScalar<bool>(node_[key]);
  if (!v) return ErrorAt(key, "expected true or false, got " + Describe(node_[key]));
  *out = *v;
  return OkStatus();
}

Status YamlNode::Get(const std::string& key, double* out) const {
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const auto v = ConvertScalar<double>(node_[key]);
  if (!v) return ErrorAt(key, "expected a number, got " + Describe(node_[key]));
  *out = *v;
  return OkStatus();
}

Status YamlNode::Get(const std::string& key, std::int64_t* out) const {
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const auto v = ConvertScalar<std::int64_t>(node_[key]);
  if (!v) return ErrorAt(key, "expected an integer, got " + Describe(node_[key]));
  *out = *v;
  return OkStatus();
}

Status YamlNode::Get(const std::string& key, int* out) const {
  std::int64_t wide = 0;
  CAMRIG_RETURN_IF_ERROR(Get(key, &wide));
  if (wide < std::numeric_limits<int>::min() || wide > std::numeric_limits<int>::max()) {
    return ErrorAt(key, "integer out of range");
  }
  *out = static_cast<int>(wide);
  return OkStatus();
}

Status YamlNode::Get(const std::string& key, std::vector<double>* out) const {
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const YAML::Node v = node_[key];
  if (!v.IsSequence()) return ErrorAt(key, "expected a list of numbers, got " + Describe(v));
  std::vector<double> values;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto d = ConvertScalar<double>(v[i]);
    if (!d)
      return ErrorAt(key, "element " + std::to_string(i) + ": expected a number, got " + Describe(v[i]));
    values.push_back(*d);
  }
  *out = std::move(values);
  return OkStatus();
}

Status YamlNode::Get(const std::string& key, std::vector<std::string>* out) const {
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const YAML::Node v = node_[key];
  if (!v.IsSequence()) return ErrorAt(key, "expected a list of strings, got " + Describe(v));
  std::vector<std::string> values;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].IsScalar()) {
      return ErrorAt(key, "element " + std::to_string(i) + ": expected a string, got " + Describe(v[i]));
    }
    values.push_back(v[i].Scalar());
  }
  *out = std::move(values);
  return OkStatus();
}

namespace {
template <typename T>
std::string RangeText(T lo, T hi) {
  std::ostringstream os;
  if (hi == std::numeric_limits<T>::max()) {
    os << ">= " << lo;
  } else {
    os << "in [" << lo << ", " << hi << "]";
  }
  return os.str();
}
}  // namespace

Status YamlNode::GetInRange(const std::string& key, double lo, double hi, double* out, bool required) const {
  if (!required && !Has(key)) return OkStatus();
  double v = 0;
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const auto d = ConvertScalar<double>(node_[key]);
  if (!d) return ErrorAt(key, "expected a number " + RangeText(lo, hi) + ", got " + Describe(node_[key]));
  v = *d;
  if (!(v >= lo && v <= hi)) {
    return ErrorAt(key, "expected a number " + RangeText(lo, hi) + ", got " + node_[key].Scalar());
  }
  *out = v;
  return OkStatus();
}

Status YamlNode::GetInRange(const std::string& key, std::int64_t lo, std::int64_t hi, std::int64_t* out,
                            bool required) const {
  if (!required && !Has(key)) return OkStatus();
  if (!Has(key)) return ErrorAt("", "missing required key '" + key + "'");
  const auto d = ConvertScalar<std::int64_t>(node_[key]);
  if (!d || *d < lo || *d > hi) {
    return ErrorAt(key, "expected an integer " + RangeText(lo, hi) + ", got " + Describe(node_[key]));
  }
  *out = *d;
  return OkStatus();
}

Status YamlNode::GetInRange(const std::string& key, int lo, int hi, int* out, bool required) const {
  std::int64_t wide = *out;
  CAMRIG_RETURN_IF_ERROR(GetInRange(key, std::int64_t{lo}, std::int64_t{hi}, &wide, required));
  *out = static_cast<int>(wide);
  return OkStatus();
}

Status YamlNode::GetChoice(const std::string& key, const std::vector<std::string>& choices, std::string* out,
                           bool required) const {
  if (!required && !Has(key)) return OkStatus();
  std::string v;
  CAMRIG_RETURN_IF_ERROR(Get(key, &v));
  if (std::find(choices.begin(), choices.end(), v) == choices.end()) {
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "" : ", ") + c;
    return ErrorAt(key, "expected one of {" + list + "}, got '" + v + "'");
  }
  *out = v;
  return OkStatus();
}

Status YamlNode::CheckKnownKeys(std::initializer_list<const char*> known) const {
  if (!node_.IsMap()) return ErrorAt("", "expected a mapping, got " + Describe(node_));
  std::set<std::string> allowed(known.begin(), known.end());
  for (const auto& kv : node_) {
    const std::string key = kv.first.Scalar();
    if (!allowed.count(key)) {
      std::string list;
      for (const auto& k : allowed) list += (list.empty() ? "" : ", ") + k;
      return Error(Errc::kInvalidArgument, LinePrefix(*file_, kv.first) + ": " + ChildPath(key) +
                                               ": unknown key (known here: " + list + ")");
    }
  }
  return OkStatus();
}

namespace {

// yaml-cpp keeps both entries of a repeated key and lookups find the first: a silent surprise for
// whoever edited the second. Every mapping in the document is checked, nested ones too.
Status CheckDuplicateKeys(const YAML::Node& node, const std::string& file, const std::string& path) {
  if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i)
      CAMRIG_RETURN_IF_ERROR(CheckDuplicateKeys(node[i], file, path + "[" + std::to_string(i) + "]"));
    return OkStatus();
  }
  if (!node.IsMap()) return OkStatus();
  std::map<std::string, int> first_line;
  for (const auto& kv : node) {
    const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : "";
    const std::string key_path = path.empty() ? key : path + "." + key;
    const int line = kv.first.Mark().line + 1;
    if (kv.first.IsScalar()) {
      if (const auto [it, inserted] = first_line.emplace(key, line); !inserted) {
        return Error(Errc::kInvalidArgument, file + ":" + std::to_string(line) + ": " + key_path +
                                                 ": duplicate key (first at line " +
                                                 std::to_string(it->second) + "); remove one of them");
      }
    }
    CAMRIG_RETURN_IF_ERROR(CheckDuplicateKeys(kv.second, file, key_path));
  }
  return OkStatus();
}

}  // namespace

Expected<YamlNode> LoadYamlString(const std::string& text, const std::string& name) {
  auto file = std::make_shared<const std::string>(name);
  try {
    YAML::Node root = YAML::Load(text);
    if (!root.IsDefined() || root.IsNull()) {
      return Error(Errc::kParse, name + ": the file is empty");
    }
    CAMRIG_RETURN_IF_ERROR(CheckDuplicateKeys(root, name, ""));
    return YamlNode(root, "", file);
  } catch (const YAML::Exception& e) {
    return Error(Errc::kParse,
                 name + ":" + std::to_string(e.mark.line + 1) + ": YAML syntax error: " + e.msg);
  }
}

Expected<YamlNode> LoadYamlFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Error(Errc::kNotFound, path + ": cannot open config file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return Error(Errc::kIo, path + ": read error");
  return LoadYamlString(buffer.str(), path);
}

}  // namespace camrig
