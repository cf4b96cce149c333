// uwar/io/files.hpp: what is read (regular files only, bounded by the bytes read) and how files
// are written (symlinks followed, devices and FIFOs written through, nothing replaced that
// is not a regular file), and every reader of uwar-core on what is not a settings file.
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <future>
#include <string>

#include <gtest/gtest.h>
#include "uwar/detect/aruco_parameters.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/io/files.hpp"
#include "uwar/pose/board.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/render/model.hpp"
#include "uwar/scene/scene.hpp"
#include "uwar/io/storage_file.hpp"

namespace {

using Kind = uwar::io::FileError::Kind;

struct TempDir {
  std::string path;
  TempDir() {
    char tmpl[] = "/tmp/uwfiles-XXXXXX";
    path = mkdtemp(tmpl);
  }
  ~TempDir() {
    std::string cmd = "rm -rf '" + path + "'";
    if (system(cmd.c_str()) != 0) fprintf(stderr, "could not remove %s\n", path.c_str());
  }
  std::string operator/(const std::string &name) const { return path + "/" + name; }
};

void write_text(const std::string &path, const std::string &text) {
  std::ofstream(path, std::ios::binary) << text;
}

std::string slurp(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

bool is_symlink(const std::string &p) {
  struct stat st;
  return lstat(p.c_str(), &st) == 0 && S_ISLNK(st.st_mode);
}

bool is_char_device(const std::string &p) {
  struct stat st;
  return lstat(p.c_str(), &st) == 0 && S_ISCHR(st.st_mode);
}

// Runs `read` on another thread and gives it 10 s: a reader blocked on a FIFO fails the test
// (and is released by opening the FIFO for writing) instead of hanging it.
std::string error_within_seconds(const std::function<void()> &read, const std::string &fifo = "") {
  auto result = std::async(std::launch::async, [&]() -> std::string {
    try {
      read();
    } catch (const std::exception &e) {
      return e.what();
    }
    return "";
  });
  if (result.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    ADD_FAILURE() << "the reader did not return within 10 s";
    if (!fifo.empty()) {
      const int fd = open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
      if (fd >= 0) close(fd);
    }
  }
  return result.get();
}

// Every whole-file reader of uwar-core, by the property that names its file.
const std::vector<std::pair<std::string, std::function<void(const std::string &)>>> &readers() {
  static const std::vector<std::pair<std::string, std::function<void(const std::string &)>>> r = {
      {"calibration", [](const std::string &p) { uwar::pose::load_calibration(p); }},
      {"dictionary-file", [](const std::string &p) { uwar::detect::load_aruco_dictionary(p); }},
      {"params-file",
       [](const std::string &p) {
         cv::aruco::DetectorParameters params;
         uwar::detect::load_detector_parameters(p, params);
       }},
      {"board-file", [](const std::string &p) { uwar::pose::load_board_file(p); }},
      {"model-location", [](const std::string &p) { uwar::render::load_obj(p); }},
      {"trajectory-location", [](const std::string &p) { uwar::scene::load_trajectory(p); }},
  };
  return r;
}

}  // namespace

TEST(FileReading, EveryReaderRefusesDevicesAtOnceSayingTheyAreNotRegularFiles) {
  // /dev/zero and /dev/urandom never end: before, calibration=/dev/zero grew to 2 GB and
  // aborted on std::bad_alloc, the others grew until killed or failed late.
  for (const char *dev : {"/dev/zero", "/dev/urandom", "/dev/null"})
    for (const auto &[name, read] : readers()) {
      const std::string e = error_within_seconds([&] { read(dev); });
      EXPECT_NE(e.find("is a character device, not a regular file"), std::string::npos) << name << " " << dev << ": " << e;
      EXPECT_NE(e.find(dev), std::string::npos) << e;
    }
}

TEST(FileReading, EveryReaderRefusesAFifoWithoutWaitingForAWriter) {
  TempDir dir;
  const std::string fifo = dir / "settings.fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const auto &[name, read] : readers()) {
    const std::string e = error_within_seconds([&] { read(fifo); }, fifo);
    EXPECT_NE(e.find("is a FIFO, not a regular file"), std::string::npos) << name << ": " << e;
  }
}

TEST(FileReading, ErrorsSayWhichKindOfFailureItIs) {
  TempDir dir;
  auto kind_of = [](const std::string &path, size_t max) {
    try {
      uwar::io::read_regular_file(path, "test file", max);
    } catch (const uwar::io::FileError &e) {
      return e.kind();
    }
    ADD_FAILURE() << path << " was read";
    return Kind::WriteFailed;
  };
  EXPECT_EQ(kind_of(dir / "missing.yml", 100), Kind::NotFound);
  EXPECT_EQ(kind_of(dir / "missing-folder/x.yml", 100), Kind::NotFound);
  EXPECT_EQ(kind_of(dir.path, 100), Kind::NotRegular);
  EXPECT_EQ(kind_of("/dev/zero", 100), Kind::NotRegular);
  write_text(dir / "big.yml", std::string(101, 'a'));
  EXPECT_EQ(kind_of(dir / "big.yml", 100), Kind::TooLarge);
  EXPECT_EQ(uwar::io::read_regular_file(dir / "big.yml", "test file", 101), std::string(101, 'a'));
  write_text(dir / "secret.yml", "a: 1\n");
  chmod((dir / "secret.yml").c_str(), 0);
  if (geteuid() != 0) {
    EXPECT_EQ(kind_of(dir / "secret.yml", 100), Kind::NotReadable);
  }
}

TEST(FileReading, ProcFilesThatSayTheyAreEmptyAreBoundedByTheBytesRead) {
  // /proc files are regular with st_size 0: only the bytes read can bound them.
  struct stat st;
  ASSERT_EQ(stat("/proc/self/maps", &st), 0);
  ASSERT_EQ(st.st_size, 0);
  try {
    uwar::io::read_regular_file("/proc/self/maps", "test file", 16);
    ADD_FAILURE() << "read past the bound";
  } catch (const uwar::io::FileError &e) {
    EXPECT_EQ(e.kind(), Kind::TooLarge) << e.what();
  }
  EXPECT_FALSE(uwar::io::read_regular_file("/proc/self/maps", "test file", 1 << 20).empty());
}

TEST(FileReading, ASparseGiantModelIsRefusedBeforeItIsRead) {
  // Before: a 2 GB sparse OBJ was read whole (one 2 GB "line" of NUL bytes).
  TempDir dir;
  const std::string obj = dir / "giant.obj";
  const int fd = open(obj.c_str(), O_WRONLY | O_CREAT, 0600);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(ftruncate(fd, (off_t) uwar::render::kMaxModelFileBytes + 1), 0);
  close(fd);
  const auto t0 = std::chrono::steady_clock::now();
  const std::string e = error_within_seconds([&] { uwar::render::load_obj(obj); });
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  EXPECT_NE(e.find("is larger than 256 MB"), std::string::npos) << e;
}

TEST(FileReading, AnErrorQuotesAtMostABoundedExcerptOfTheBadLine) {
  // Before: an OBJ error echoed the whole line (50 MB in the report that found it).
  TempDir dir;
  const std::string obj = dir / "long-line.obj";
  write_text(obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 " + std::string(1 << 20, '9') + "x\n");
  std::string e = error_within_seconds([&] { uwar::render::load_obj(obj); });
  EXPECT_NE(e.find("line 4"), std::string::npos) << e.substr(0, 300);
  EXPECT_LT(e.size(), 400u) << e.substr(0, 300);
  write_text(obj, "v 0 0 " + std::string(1 << 20, 'z') + "\n");
  e = error_within_seconds([&] { uwar::render::load_obj(obj); });
  EXPECT_NE(e.find("line 1"), std::string::npos) << e.substr(0, 300);
  EXPECT_LT(e.size(), 400u) << e.substr(0, 300);
  const std::string csv = dir / "long-line.csv";
  write_text(csv, "0, 0, 0, 1, 0, 0, " + std::string(1 << 20, 'q') + "\n");
  e = error_within_seconds([&] { uwar::scene::load_trajectory(csv); });
  EXPECT_NE(e.find("line 1"), std::string::npos) << e.substr(0, 300);
  EXPECT_LT(e.size(), 400u) << e.substr(0, 300);
}

TEST(FileWriting, ASymlinkIsFollowedAndItsTargetWrittenNotReplaced) {
  TempDir dir;
  const std::string target = dir / "real.json", link = dir / "link.json";
  write_text(target, "old");
  ASSERT_EQ(symlink("real.json", link.c_str()), 0);
  uwar::io::write_file_replacing(link, "summary-location", "new\n");
  EXPECT_TRUE(is_symlink(link));
  EXPECT_EQ(slurp(target), "new\n");
  // A dangling symlink: its target is created, the link stays.
  const std::string dangling = dir / "dangling.json";
  ASSERT_EQ(symlink("created.json", dangling.c_str()), 0);
  uwar::io::write_file_replacing(dangling, "summary-location", "made\n");
  EXPECT_TRUE(is_symlink(dangling));
  EXPECT_EQ(slurp(dir / "created.json"), "made\n");
  // The same for a file written piece by piece.
  uwar::io::OutputFile f;
  f.open(link, "location");
  f.write("line\n");
  f.close();
  EXPECT_TRUE(is_symlink(link));
  EXPECT_EQ(slurp(target), "line\n");
}

TEST(FileWriting, ANullDeviceIsWrittenThroughNotReplacedByAFile) {
  // Before: summary-location on a device node was replaced by a regular file (tmp + rename).
  if (geteuid() != 0) GTEST_SKIP() << "mknod needs root";
  TempDir dir;
  const std::string dev = dir / "null";
  ASSERT_EQ(mknod(dev.c_str(), S_IFCHR | 0666, makedev(1, 3)), 0) << strerror(errno);
  uwar::io::write_file_replacing(dev, "summary-location", "summary\n");
  EXPECT_TRUE(is_char_device(dev));
  uwar::io::OutputFile f;
  f.open(dev, "location");
  f.write("line\n");
  f.close();
  EXPECT_TRUE(is_char_device(dev));
  // And no temporary file is left beside it.
  EXPECT_EQ(system(("test $(ls -A '" + dir.path + "' | wc -l) -eq 1").c_str()), 0);
}

TEST(FileWriting, ARegularFileIsReplacedAtomicallyKeepingItsPermissions) {
  TempDir dir;
  const std::string p = dir / "summary.json";
  write_text(p, "old");
  chmod(p.c_str(), 0640);
  struct stat before;
  ASSERT_EQ(stat(p.c_str(), &before), 0);
  uwar::io::write_file_replacing(p, "summary-location", "new");
  struct stat after;
  ASSERT_EQ(stat(p.c_str(), &after), 0);
  EXPECT_EQ(slurp(p), "new");
  EXPECT_NE(before.st_ino, after.st_ino);  // a new file renamed over it
  EXPECT_EQ(after.st_mode & 07777, 0640u);
  EXPECT_EQ(system(("test $(ls -A '" + dir.path + "' | wc -l) -eq 1").c_str()), 0);
}

TEST(FileWriting, FoldersFifosWithoutReaderAndMissingFoldersAreClearErrors) {
  TempDir dir;
  auto error_of = [](const std::function<void()> &f) {
    try {
      f();
    } catch (const uwar::io::FileError &e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of([&] { uwar::io::write_file_replacing(dir.path, "summary-location", "x"); }).find("is a directory"),
            std::string::npos);
  EXPECT_NE(error_of([&] { uwar::io::write_file_replacing(dir / "no/such.json", "summary-location", "x"); })
                .find("its folder '" + dir / "no" + "' does not exist"),
            std::string::npos);
  const std::string fifo = dir / "out.fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  uwar::io::OutputFile f;
  EXPECT_NE(error_of([&] { f.open(fifo, "location"); }).find("is a FIFO that no process reads"), std::string::npos);
  // With a reader, a FIFO is written through.
  const int reader = open(fifo.c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(reader, 0);
  f.open(fifo, "location");
  f.write("through\n");
  f.close();
  char buf[16] = {};
  EXPECT_EQ(read(reader, buf, sizeof buf), 8);
  EXPECT_STREQ(buf, "through\n");
  close(reader);
}

TEST(FileWriting, AFullDiskIsAnErrorOnTheWrite) {
  uwar::io::OutputFile f;
  f.open("/dev/full", "truth-location");
  try {
    f.write("a line\n");
    ADD_FAILURE() << "the write to /dev/full did not fail";
  } catch (const uwar::io::FileError &e) {
    EXPECT_EQ(e.kind(), Kind::WriteFailed);
    EXPECT_NE(std::string(e.what()).find("No space left on device"), std::string::npos) << e.what();
  }
  // Whole-file writes on a full device of its own (never /dev/full: a writer that replaces
  // devices would break the machine's).
  if (geteuid() != 0) GTEST_SKIP() << "mknod needs root";
  TempDir dir;
  const std::string full = dir / "full";
  ASSERT_EQ(mknod(full.c_str(), S_IFCHR | 0666, makedev(1, 7)), 0) << strerror(errno);
  EXPECT_THROW(uwar::io::write_file_replacing(full, "summary-location", "x"), uwar::io::FileError);
  EXPECT_TRUE(is_char_device(full));
}

TEST(FileWriting, SameOutputFileComparesResolvedPaths) {
  TempDir dir;
  const std::string a = dir / "a.json";
  EXPECT_TRUE(uwar::io::same_output_file(a, dir.path + "/./a.json"));  // neither exists yet
  write_text(a, "x");
  ASSERT_EQ(symlink("a.json", (dir / "l.json").c_str()), 0);
  ASSERT_EQ(link(a.c_str(), (dir / "hard.json").c_str()), 0);
  EXPECT_TRUE(uwar::io::same_output_file(a, dir / "l.json"));
  EXPECT_TRUE(uwar::io::same_output_file(a, dir / "hard.json"));
  EXPECT_TRUE(uwar::io::same_output_file(a, dir.path + "/../" + dir.path.substr(dir.path.rfind('/') + 1) + "/a.json"));
  EXPECT_FALSE(uwar::io::same_output_file(a, dir / "b.json"));
  EXPECT_FALSE(uwar::io::same_output_file("/dev/null", "/dev/null"));  // two writers of a device lose nothing
}

TEST(FileWriting, ExcerptIsBoundedAndOnOneLine) {
  EXPECT_EQ(uwar::io::excerpt("short"), "short");
  EXPECT_EQ(uwar::io::excerpt("a\nb\tc"), "a?b?c");
  const std::string e = uwar::io::excerpt(std::string(1000, 'x'));
  EXPECT_EQ(e, std::string(60, 'x') + "... (1000 characters)");
}
