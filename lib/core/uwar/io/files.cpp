#include "uwar/io/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace uwar::io {

namespace {

using Kind = FileError::Kind;

std::string error_text(int e) {
  char buf[256];
  // GNU strerror_r returns the message (which may not be buf).
  return ::strerror_r(e, buf, sizeof buf);
}

std::string bytes_text(size_t n) {
  if (n >= (1u << 20) && n % (1u << 20) == 0) return std::to_string(n >> 20) + " MB";
  if (n >= 1024 && n % 1024 == 0) return std::to_string(n >> 10) + " kB";
  return std::to_string(n) + " bytes";
}

// "dir" and "base" of a path, as the kernel sees them ("a" -> ".", "a"; "/a" -> "/", "a").
void split_path(const std::string &p, std::string *dir, std::string *base) {
  const size_t slash = p.rfind('/');
  if (slash == std::string::npos) {
    *dir = ".";
    *base = p;
  } else {
    *dir = slash == 0 ? "/" : p.substr(0, slash);
    *base = p.substr(slash + 1);
  }
}

std::string real_path(const std::string &p, int *err) {
  char *r = ::realpath(p.c_str(), nullptr);
  if (!r) {
    *err = errno;
    return "";
  }
  std::string out(r);
  std::free(r);
  return out;
}

OutputTarget resolve(const std::string &path, const std::string &what, bool need_folder) {
  const std::string name = what + " '" + path + "'";
  if (path.empty()) throw FileError(Kind::NotWritable, what + ": no path given");
  OutputTarget t;
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) {
    t.exists = true;
    t.dev = st.st_dev;
    t.ino = st.st_ino;
    if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) {
      t.through = true;
      t.target = path;
      return t;
    }
    if (!S_ISREG(st.st_mode))
      throw FileError(Kind::NotRegular, name + ": is " + file_type_name(st.st_mode) +
                                            ": refused (uwar writes regular files, character devices and FIFOs)");
    int err = 0;
    t.target = real_path(path, &err);
    if (t.target.empty()) throw FileError(Kind::NotWritable, name + ": cannot be written: " + error_text(err));
    if (::access(t.target.c_str(), W_OK) != 0)
      throw FileError(Kind::NotWritable, name + ": is not writable: " + error_text(errno));
  } else {
    const int e = errno;
    if (e != ENOENT) throw FileError(Kind::NotWritable, name + ": cannot be written: " + error_text(e));
    // A new path or a dangling symlink: follow the links to the name that will be created.
    std::string p = path;
    for (int hops = 0;; ++hops) {
      struct stat l;
      if (::lstat(p.c_str(), &l) != 0 || !S_ISLNK(l.st_mode)) break;
      if (hops >= 40) throw FileError(Kind::NotWritable, name + ": too many levels of symbolic links");
      std::vector<char> buf(PATH_MAX + 1);
      const ssize_t n = ::readlink(p.c_str(), buf.data(), buf.size() - 1);
      if (n <= 0) throw FileError(Kind::NotWritable, name + ": cannot read its symbolic link: " + error_text(errno));
      const std::string link(buf.data(), (size_t) n);
      std::string dir, base;
      split_path(p, &dir, &base);
      p = link[0] == '/' ? link : dir + "/" + link;
    }
    need_folder = true;  // a new file is created in its folder
    t.target = p;
  }
  std::string dir, base;
  split_path(t.target, &dir, &base);
  if (base.empty() || base == "." || base == "..")
    throw FileError(Kind::NotRegular, name + ": names a folder, not a file");
  if (!need_folder) return t;
  int err = 0;
  const std::string real_dir = real_path(dir, &err);
  if (real_dir.empty())
    throw FileError(err == ENOENT ? Kind::NotFound : Kind::NotWritable,
                    name + ": its folder '" + dir + "' " + (err == ENOENT ? "does not exist" : "cannot be used: " + error_text(err)));
  struct stat d;
  if (::stat(real_dir.c_str(), &d) != 0 || !S_ISDIR(d.st_mode))
    throw FileError(Kind::NotWritable, name + ": '" + dir + "' is not a folder");
  if (::access(real_dir.c_str(), W_OK) != 0)
    throw FileError(Kind::NotWritable, name + ": its folder '" + dir + "' is not writable: " + error_text(errno));
  t.target = real_dir + (real_dir == "/" ? "" : "/") + base;
  return t;
}

void write_all(int fd, const char *data, size_t size, const std::string &name) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw FileError(Kind::WriteFailed, name + ": cannot be written: " + error_text(n < 0 ? errno : ENOSPC));
    data += n;
    size -= (size_t) n;
  }
}

}  // namespace

std::string file_type_name(mode_t mode) {
  if (S_ISREG(mode)) return "a regular file";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

std::string read_regular_file(const std::string &path, const std::string &what, size_t max_bytes) {
  const std::string name = what + " '" + path + "'";
  auto open_error = [&](int e) {
    return FileError(e == ENOENT || e == ENOTDIR ? Kind::NotFound : Kind::NotReadable,
                     name + ": cannot be opened: " + error_text(e));
  };
  auto too_large = [&]() {
    return FileError(Kind::TooLarge, name + ": is larger than " + bytes_text(max_bytes) + ": refused");
  };
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw open_error(errno);
  // Checked before opening: opening a FIFO would wait for a writer, a device may act on it.
  if (!S_ISREG(st.st_mode))
    throw FileError(Kind::NotRegular, name + ": is " + file_type_name(st.st_mode) + ", not a regular file");
  if ((unsigned long long) st.st_size > max_bytes) throw too_large();
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) throw open_error(errno);
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closer{fd};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))  // replaced since the stat
    throw FileError(Kind::NotRegular, name + ": is not a regular file");
  std::string out;
  out.resize(std::min<size_t>((size_t) st.st_size, max_bytes) + 1);
  size_t got = 0;
  for (;;) {
    if (got == out.size()) {
      if (got > max_bytes) throw too_large();  // the file grew while being read
      out.resize(std::min(max_bytes + 1, std::max<size_t>(out.size() * 2, 4096)));
    }
    const ssize_t n = ::read(fd, &out[got], out.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw FileError(Kind::NotReadable, name + ": cannot be read: " + error_text(errno));
    if (n == 0) break;
    got += (size_t) n;
    if (got > max_bytes) throw too_large();
  }
  out.resize(got);
  return out;
}

OutputTarget resolve_output(const std::string &path, const std::string &what, bool replacing) {
  return resolve(path, what, replacing);
}

bool same_output_file(const std::string &a, const std::string &b) {
  OutputTarget ta, tb;
  try {
    ta = resolve(a, "file", false);
    tb = resolve(b, "file", false);
  } catch (const FileError &) {
    return false;  // reported when the file is opened
  }
  if (ta.through || tb.through) return false;
  if (ta.exists && tb.exists) return ta.dev == tb.dev && ta.ino == tb.ino;
  return ta.target == tb.target;
}

void write_file_replacing(const std::string &path, const std::string &what, const std::string &data) {
  const std::string name = what + " '" + path + "'";
  const OutputTarget t = resolve(path, what, true);
  if (t.through) {
    OutputFile f;
    f.open(path, what);
    f.write(data);
    f.close();
    return;
  }
  static std::atomic<unsigned> counter{0};
  std::string tmp;
  int fd = -1;
  for (int attempt = 0; fd < 0; ++attempt) {
    tmp = t.target + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
    fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0 && (errno != EEXIST || attempt > 100))
      throw FileError(Kind::NotWritable, name + ": cannot create '" + tmp + "': " + error_text(errno));
  }
  try {
    struct stat st;
    if (t.exists && ::stat(t.target.c_str(), &st) == 0) (void) ::fchmod(fd, st.st_mode & 07777);
    write_all(fd, data.data(), data.size(), name);
    const int r = ::close(fd);
    fd = -1;
    if (r != 0) throw FileError(Kind::WriteFailed, name + ": cannot be written: " + error_text(errno));
    if (::rename(tmp.c_str(), t.target.c_str()) != 0)
      throw FileError(Kind::WriteFailed, name + ": cannot replace '" + t.target + "': " + error_text(errno));
  } catch (...) {
    if (fd >= 0) ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
}

OutputFile::~OutputFile() { close_quietly(); }

void OutputFile::open(const std::string &path, const std::string &what) {
  close_quietly();
  const std::string name = what + " '" + path + "'";
  const OutputTarget t = resolve(path, what, false);
  int flags = O_WRONLY | O_CLOEXEC | O_NOCTTY;
  // A FIFO without a reader: ENXIO now rather than a start that never returns.
  flags |= t.through ? O_NONBLOCK : O_CREAT | O_TRUNC;
  const int fd = ::open(t.through ? path.c_str() : t.target.c_str(), flags, 0666);
  if (fd < 0) {
    const int e = errno;
    throw FileError(Kind::NotWritable,
                    name + (e == ENXIO ? ": is a FIFO that no process reads" : ": cannot be opened for writing: " + error_text(e)));
  }
  if (t.through) ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  fd_ = fd;
  path_ = path;
  what_ = what;
}

void OutputFile::write(const char *data, size_t size) {
  if (fd_ < 0) throw FileError(Kind::WriteFailed, what_ + " '" + path_ + "': not open");
  write_all(fd_, data, size, what_ + " '" + path_ + "'");
}

void OutputFile::close() {
  if (fd_ < 0) return;
  const int r = ::close(fd_);
  fd_ = -1;
  if (r != 0) throw FileError(Kind::WriteFailed, what_ + " '" + path_ + "': cannot be written: " + error_text(errno));
}

void OutputFile::close_quietly() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

std::string excerpt(const std::string &text, size_t max) {
  std::string out;
  const size_t n = std::min(text.size(), max);
  out.reserve(n + 3);
  for (size_t i = 0; i < n; ++i) {
    const unsigned char c = (unsigned char) text[i];
    out += (c < 0x20 || c == 0x7f) ? '?' : (char) c;
  }
  if (text.size() > max) out += "... (" + std::to_string(text.size()) + " characters)";
  return out;
}

}  // namespace uwar::io
