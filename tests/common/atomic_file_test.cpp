#include "common/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>

namespace camrig {
namespace {

namespace fs = std::filesystem;

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("camrig_atomic_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(AtomicFileTest, WritesAndLeavesNoTemporary) {
  const std::string path = (dir_ / "frame.json").string();
  ASSERT_TRUE(WriteFileAtomic(path, std::string_view("{\"a\":1}")).ok());
  auto text = ReadFileToString(path);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(*text, "{\"a\":1}");
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++entries;
  EXPECT_EQ(entries, 1);
}

TEST_F(AtomicFileTest, ReplacesExistingFileWhole) {
  const std::string path = (dir_ / "manifest.json").string();
  ASSERT_TRUE(WriteFileAtomic(path, std::string_view("old contents that are longer")).ok());
  ASSERT_TRUE(WriteFileAtomic(path, std::string_view("new")).ok());
  EXPECT_EQ(*ReadFileToString(path), "new");
}

TEST_F(AtomicFileTest, UnwritableDirectoryNamesThePath) {
  const Status s = WriteFileAtomic((dir_ / "missing" / "x.png").string(), std::string_view("x"));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message().find("missing"), std::string::npos);
}

TEST_F(AtomicFileTest, MoveFileKeepsContent) {
  const std::string from = (dir_ / "a.bin").string();
  fs::create_directories(dir_ / "dest");
  const std::string to = (dir_ / "dest" / "a.bin").string();
  ASSERT_TRUE(WriteFileAtomic(from, std::string_view("pixels")).ok());
  ASSERT_TRUE(MoveFileAtomic(from, to).ok());
  EXPECT_FALSE(fs::exists(from));
  EXPECT_EQ(*ReadFileToString(to), "pixels");
}

}  // namespace
}  // namespace camrig
