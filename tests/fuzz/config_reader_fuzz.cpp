// libFuzzer target: the YAML config reader. Any input must give a value or an Error naming the
// file (and a line), never a crash, an exception or a hang; every typed getter is tried on every key.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "common/yaml_reader.h"

namespace {

void Walk(const camrig::YamlNode& node, int depth) {
  if (depth > 8) return;
  if (node.IsSequence()) {
    auto elements = node.Elements();
    if (elements.ok())
      for (const auto& e : *elements) Walk(e, depth + 1);
    return;
  }
  if (!node.IsMap()) return;
  for (const std::string& key : node.Keys()) {
    std::string s;
    bool b = false;
    double d = 0;
    std::int64_t i64 = 0;
    int i = 0;
    std::vector<double> dv;
    std::vector<std::string> sv;
    (void)node.Get(key, &s);
    (void)node.Get(key, &b);
    (void)node.Get(key, &d);
    (void)node.Get(key, &i64);
    (void)node.Get(key, &i);
    (void)node.Get(key, &dv);
    (void)node.Get(key, &sv);
    (void)node.GetInRange(key, -1.0, 1.0, &d, false);
    (void)node.GetInRange(key, 1, 64, &i, true);
    (void)node.GetChoice(key, {"still", "burst", "gate"}, &s, false);
    if (auto child = node.OptionalChild(key)) Walk(*child, depth + 1);
  }
  (void)node.CheckKnownKeys({"camera", "trigger", "storage"});
  (void)node.ErrorAt("", "probe");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto doc = camrig::LoadYamlString(text, "fuzz.yaml");
  if (!doc.ok()) {
    if (doc.error().message().rfind("fuzz.yaml", 0) != 0) std::abort();  // errors name the file
    return 0;
  }
  Walk(*doc, 0);
  return 0;
}
