#include "common/atomic_file.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <thread>
#include <vector>

#include "common/unique_fd.h"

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

TEST_F(AtomicFileTest, RefuseNeverReplacesAnExistingFile) {
  const std::string path = (dir_ / "cam0_000000.png").string();
  ASSERT_TRUE(WriteFileAtomic(path, std::string_view("first frame"), Existing::kRefuse).ok());
  const Status again = WriteFileAtomic(path, std::string_view("second"), Existing::kRefuse);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code(), Errc::kAlreadyExists);
  EXPECT_EQ(*ReadFileToString(path), "first frame");
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++entries;
  EXPECT_EQ(entries, 1) << "the refused temporary must be removed";
}

TEST_F(AtomicFileTest, MoveRefusesAnExistingDestinationAndKeepsTheSource) {
  const std::string from = (dir_ / "a.png").string();
  const std::string to = (dir_ / "b.png").string();
  ASSERT_TRUE(WriteFileAtomic(from, std::string_view("spooled")).ok());
  ASSERT_TRUE(WriteFileAtomic(to, std::string_view("on the share")).ok());
  const Status moved = MoveFileAtomic(from, to, Existing::kRefuse);
  ASSERT_FALSE(moved.ok());
  EXPECT_EQ(moved.error().code(), Errc::kAlreadyExists);
  EXPECT_EQ(*ReadFileToString(to), "on the share");
  EXPECT_EQ(*ReadFileToString(from), "spooled");
}

TEST_F(AtomicFileTest, ConcurrentWritersOfOneFileNeverShareATemporary) {
  // Two writer threads rewriting one manifest: with a shared temporary name one rename failed.
  const std::string path = (dir_ / "manifest.json").string();
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      const std::string text(4096, static_cast<char>('a' + t));
      for (int i = 0; i < 100; ++i)
        if (!WriteFileAtomic(path, std::string_view(text)).ok()) ++failures;
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(failures.load(), 0);
  const auto text = ReadFileToString(path);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->size(), 4096u);
  EXPECT_EQ(std::count(text->begin(), text->end(), text->front()), 4096);
}

TEST_F(AtomicFileTest, WritesUnderADirectoryFdFollowTheDirectoryNotThePath) {
  fs::create_directories(dir_ / "share");
  UniqueFd share(::open((dir_ / "share").c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  ASSERT_TRUE(share.valid());
  // The share goes away and an empty directory appears under its name (an unmounted share).
  fs::rename(dir_ / "share", dir_ / "share-away");
  fs::create_directories(dir_ / "share");
  ASSERT_TRUE(MakeDirectoriesAt(share.get(), "share", "s1/cam0").ok());
  ASSERT_TRUE(WriteFileAtomicAt(share.get(), "share", "s1/cam0/x.png", "px", 2, Existing::kRefuse).ok());
  EXPECT_TRUE(fs::exists(dir_ / "share-away" / "s1" / "cam0" / "x.png"));
  EXPECT_TRUE(fs::is_empty(dir_ / "share"));
}

TEST_F(AtomicFileTest, TemporaryNamesAreRecognised) {
  EXPECT_TRUE(IsAtomicTemporaryName(".cam0_000001.png.tmp123.4"));
  EXPECT_TRUE(IsAtomicTemporaryName(".manifest.json.tmp99"));
  EXPECT_FALSE(IsAtomicTemporaryName("cam0_000001.png"));
  EXPECT_FALSE(IsAtomicTemporaryName(".camrig-storage"));
}

}  // namespace
}  // namespace camrig
