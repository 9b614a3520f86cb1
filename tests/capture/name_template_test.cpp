#include "capture/name_template.h"

#include <gtest/gtest.h>

namespace camrig {
namespace {

TEST(NameTemplate, PadsNumbersAndInsertsText) {
  auto name = RenderTemplate(
      "{camera}_{frame:06}_t{trigger}",
      {{"camera", std::string("cam0")}, {"frame", std::uint64_t{42}}, {"trigger", std::uint64_t{7}}});
  ASSERT_TRUE(name.ok()) << name.error().message();
  EXPECT_EQ(*name, "cam0_000042_t7");
}

TEST(NameTemplate, NumberWiderThanPadIsKeptWhole) {
  auto name = RenderTemplate("{frame:03}", {{"frame", std::uint64_t{123456}}});
  ASSERT_TRUE(name.ok());
  EXPECT_EQ(*name, "123456");
}

TEST(NameTemplate, UnknownPlaceholderIsNamed) {
  auto name = RenderTemplate("{camera}_{frmae}", {{"camera", std::string("cam0")}});
  ASSERT_FALSE(name.ok());
  EXPECT_NE(name.error().message().find("{frmae}"), std::string::npos) << name.error().message();
}

TEST(NameTemplate, SyntaxErrors) {
  EXPECT_FALSE(TemplatePlaceholders("{camera").ok());
  EXPECT_FALSE(TemplatePlaceholders("camera}").ok());
  EXPECT_FALSE(TemplatePlaceholders("{frame:6}").ok());
  EXPECT_FALSE(TemplatePlaceholders("{}").ok());
  auto text_pad = RenderTemplate("{camera:04}", {{"camera", std::string("cam0")}});
  EXPECT_FALSE(text_pad.ok());
  auto names = TemplatePlaceholders("{session}/{frame:08}");
  ASSERT_TRUE(names.ok());
  EXPECT_EQ(*names, (std::vector<std::string>{"session", "frame"}));
}

TEST(SessionName, AcceptsContractCharactersOnly) {
  EXPECT_TRUE(CheckSessionName("slope-01").ok());
  EXPECT_TRUE(CheckSessionName("A.b_c-9").ok());
  EXPECT_FALSE(CheckSessionName("").ok());
  EXPECT_FALSE(CheckSessionName(".hidden").ok());
  EXPECT_FALSE(CheckSessionName("a/b").ok());
  EXPECT_FALSE(CheckSessionName("with space").ok());
  EXPECT_FALSE(CheckSessionName(std::string(65, 'a')).ok());
  EXPECT_TRUE(CheckSessionName(std::string(64, 'a')).ok());
}

}  // namespace
}  // namespace camrig
