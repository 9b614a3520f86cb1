// ParseLineConfig, the backend factories and LockoutFilter.
#include <gtest/gtest.h>

#include "gpio/gpio.h"

namespace camrig {
namespace {

Expected<LineConfig> Parse(const std::string& yaml, bool is_input) {
  CAMRIG_ASSIGN_OR_RETURN(YamlNode root, LoadYamlString(yaml, "node.yaml"));
  CAMRIG_ASSIGN_OR_RETURN(YamlNode section, root.Child("trigger"));
  LineConfig config;
  CAMRIG_RETURN_IF_ERROR(ParseLineConfig(section, is_input, &config));
  return config;
}

TEST(ParseLineConfigTest, ReadsEveryKey) {
  const auto config = Parse(
      "trigger:\n"
      "  backend: gpiod\n"
      "  bus_path: /run/x\n"
      "  chip: pinctrl-rp1\n"
      "  line: GPIO17\n"
      "  edge: falling\n"
      "  bias: pull-up\n"
      "  active_low: true\n"
      "  consumer: camrig-node\n",
      true);
  ASSERT_TRUE(config.ok()) << config.error().message();
  EXPECT_EQ(config->backend, "gpiod");
  EXPECT_EQ(config->bus_path, "/run/x");
  EXPECT_EQ(config->chip, "pinctrl-rp1");
  EXPECT_EQ(config->line, "GPIO17");
  EXPECT_EQ(config->edge, EdgeSelect::kFalling);
  EXPECT_EQ(config->bias, LineBias::kPullUp);
  EXPECT_TRUE(config->active_low);
  EXPECT_EQ(config->consumer, "camrig-node");
}

TEST(ParseLineConfigTest, AbsentKeysKeepDefaults) {
  const auto config = Parse("trigger:\n  line: shutter\n", true);
  ASSERT_TRUE(config.ok()) << config.error().message();
  const LineConfig defaults;
  EXPECT_EQ(config->backend, defaults.backend);
  EXPECT_EQ(config->bus_path, defaults.bus_path);
  EXPECT_EQ(config->line, "shutter");
  EXPECT_EQ(config->edge, EdgeSelect::kRising);
  EXPECT_EQ(config->bias, LineBias::kAsIs);
  EXPECT_FALSE(config->active_low);
}

TEST(ParseLineConfigTest, EdgeAndBiasWords) {
  for (const auto& [word, edge] :
       {std::pair{"rising", EdgeSelect::kRising}, std::pair{"both", EdgeSelect::kBoth}}) {
    const auto config = Parse(std::string("trigger:\n  edge: ") + word + "\n", true);
    ASSERT_TRUE(config.ok()) << config.error().message();
    EXPECT_EQ(config->edge, edge);
  }
  for (const auto& [word, bias] :
       {std::pair{"as-is", LineBias::kAsIs}, std::pair{"disabled", LineBias::kDisabled},
        std::pair{"pull-down", LineBias::kPullDown}}) {
    const auto config = Parse(std::string("trigger:\n  bias: ") + word + "\n", true);
    ASSERT_TRUE(config.ok()) << config.error().message();
    EXPECT_EQ(config->bias, bias);
  }
}

void ExpectError(const std::string& yaml, bool is_input, const std::vector<std::string>& fragments) {
  const auto config = Parse(yaml, is_input);
  ASSERT_FALSE(config.ok()) << yaml;
  EXPECT_EQ(config.error().code(), Errc::kInvalidArgument);
  for (const auto& fragment : fragments) {
    EXPECT_NE(config.error().message().find(fragment), std::string::npos)
        << "'" << config.error().message() << "' lacks '" << fragment << "'";
  }
}

TEST(ParseLineConfigTest, UnknownKeyNamesFileLineAndKey) {
  ExpectError("trigger:\n  line: x\n  edeg: rising\n", true, {"node.yaml:3", "trigger.edeg", "unknown key"});
}

TEST(ParseLineConfigTest, BadValuesNameFileLineAndKey) {
  ExpectError("trigger:\n  edge: up\n", true,
              {"node.yaml:2", "trigger.edge", "rising, falling, both", "'up'"});
  ExpectError("trigger:\n  line: x\n  bias: strong\n", true, {"node.yaml:3", "trigger.bias", "'strong'"});
  ExpectError("trigger:\n  active_low: maybe\n", true,
              {"node.yaml:2", "trigger.active_low", "true or false"});
  ExpectError("trigger:\n\n  backend: sysfs\n", true,
              {"node.yaml:3", "trigger.backend", "fake, gpiod", "'sysfs'"});
  ExpectError("trigger:\n  line: [1, 2]\n", true, {"node.yaml:2", "trigger.line", "expected a string"});
  ExpectError("trigger:\n  line: ''\n", true, {"trigger.line"});
}

TEST(ParseLineConfigTest, FakeLineNameMustBeAFileName) {
  ExpectError("trigger:\n  backend: fake\n  line: ../etc\n", true,
              {"node.yaml:3", "trigger.line", "[A-Za-z0-9_.-]"});
  // The same name is fine for gpiod, where it is a kernel line name.
  EXPECT_TRUE(Parse("trigger:\n  backend: gpiod\n  line: 'PIN 11 [GPIO17]'\n", true).ok());
}

TEST(ParseLineConfigTest, OutputsHaveNoEdge) {
  ExpectError("trigger:\n  line: relay\n  edge: rising\n", false,
              {"node.yaml:3", "trigger.edge", "unknown key"});
  EXPECT_TRUE(Parse("trigger:\n  line: relay\n  active_low: true\n", false).ok());
}

TEST(ParseLineConfigTest, NotAMapping) {
  ExpectError("trigger: 17\n", true, {"trigger", "expected a mapping"});
}

TEST(BackendFactoryTest, UnknownBackendListsTheBackends) {
  LineConfig config;
  config.backend = "sysfs";
  const auto source = OpenEdgeSource(config);
  ASSERT_FALSE(source.ok());
  EXPECT_EQ(source.error().code(), Errc::kInvalidArgument);
  EXPECT_NE(source.error().message().find("'sysfs'"), std::string::npos);
  EXPECT_NE(source.error().message().find("fake, gpiod"), std::string::npos) << source.error().message();
  const auto output = OpenOutputLine(config);
  ASSERT_FALSE(output.ok());
  EXPECT_NE(output.error().message().find("fake, gpiod"), std::string::npos);
}

EdgeEvent At(Nanos t, std::uint64_t sequence) {
  EdgeEvent event;
  event.timestamp = t;
  event.sequence = sequence;
  return event;
}

TEST(LockoutFilterTest, BouncingContactIsCountedOnce) {
  LockoutFilter filter(1 * kNanosPerMilli);
  // A relay closing: the first contact, then three bounces within 1 ms.
  const Nanos t0 = 5 * kNanosPerSecond;
  EXPECT_TRUE(filter.Accept(At(t0, 1)));
  EXPECT_FALSE(filter.Accept(At(t0 + 80 * kNanosPerMicro, 2)));
  EXPECT_FALSE(filter.Accept(At(t0 + 310 * kNanosPerMicro, 3)));
  EXPECT_FALSE(filter.Accept(At(t0 + 999 * kNanosPerMicro, 4)));
  EXPECT_EQ(filter.locked_out(), 3u);
  // The next trigger, 100 ms later, is accepted, and so is one exactly one lockout after it.
  EXPECT_TRUE(filter.Accept(At(t0 + 100 * kNanosPerMilli, 5)));
  EXPECT_TRUE(filter.Accept(At(t0 + 101 * kNanosPerMilli, 6)));
  EXPECT_EQ(filter.locked_out(), 3u);
  EXPECT_EQ(filter.missed(), 0u);
}

TEST(LockoutFilterTest, LockoutRunsFromTheLastAcceptedEdgeNotTheLastBounce) {
  LockoutFilter filter(1 * kNanosPerMilli);
  EXPECT_TRUE(filter.Accept(At(0, 1)));
  EXPECT_FALSE(filter.Accept(At(600 * kNanosPerMicro, 2)));
  // 1.2 ms after the accepted edge, 0.6 ms after the bounce: a new edge.
  EXPECT_TRUE(filter.Accept(At(1200 * kNanosPerMicro, 3)));
}

TEST(LockoutFilterTest, SequenceGapsAreMissedEdges) {
  LockoutFilter filter(1 * kNanosPerMilli);
  EXPECT_TRUE(filter.Accept(At(0, 41)));  // the first event sets the base: earlier edges are not "missed"
  EXPECT_TRUE(filter.Accept(At(10 * kNanosPerMilli, 42)));
  EXPECT_TRUE(filter.Accept(At(20 * kNanosPerMilli, 45)));
  EXPECT_EQ(filter.missed(), 2u);
  // A gap on a locked-out edge still counts.
  EXPECT_FALSE(filter.Accept(At(20 * kNanosPerMilli + 1, 47)));
  EXPECT_EQ(filter.missed(), 3u);
  EXPECT_EQ(filter.locked_out(), 1u);
}

TEST(LockoutFilterTest, ReopenedSourceRestartsTheSequence) {
  LockoutFilter filter(0);
  EXPECT_TRUE(filter.Accept(At(0, 100)));
  EXPECT_TRUE(filter.Accept(At(1, 1)));  // sequence went backwards: no gap
  EXPECT_TRUE(filter.Accept(At(2, 3)));
  EXPECT_EQ(filter.missed(), 1u);
}

TEST(LockoutFilterTest, ZeroLockoutAcceptsEverything) {
  LockoutFilter filter(0);
  EXPECT_TRUE(filter.Accept(At(7, 1)));
  EXPECT_TRUE(filter.Accept(At(7, 2)));
  EXPECT_EQ(filter.locked_out(), 0u);
}

}  // namespace
}  // namespace camrig
