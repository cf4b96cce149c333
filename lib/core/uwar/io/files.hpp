// Every file uwar's C++ side reads whole or writes goes through here, so that one rule holds
// for all of them (docs/reliability.md):
//  - Reading: only a regular file is read (a FIFO, device, socket or folder is refused without
//    blocking), and at most `max_bytes` bytes, counted as they are read (a file that grows, or
//    a /proc file whose size says 0, cannot get past the bound; a sparse file is refused by its
//    size before anything is read).
//  - Writing: a new path or a regular file is written; a symlink is followed and its target
//    written (never replaced by a file); a character device or a FIFO (/dev/null,
//    /dev/stdout, a pipe) is written through; a folder, block device or socket is refused.
//    Whole-file writes (write_file_replacing) replace a regular file atomically: a reader sees
//    the old file or the new one, never half of it. Every write and the close are checked.
// Errors are uwar::FileError, whose kind says what went wrong, so that an element can map it
// to a GStreamer error code; the message names `what` ("calibration file") and the path.
#pragma once

#include <sys/types.h>

#include <string>

#include "uwar/error.hpp"
#include "uwar/marker.hpp"

namespace uwar::io {

class FileError : public Error {
 public:
  enum class Kind {
    NotFound,     // no such file (or a folder on the way does not exist)
    NotReadable,  // exists, cannot be opened or read (permissions, I/O error)
    NotRegular,   // a folder, FIFO, device or socket where a regular file is needed
    TooLarge,     // more bytes than the reader's bound
    NotWritable,  // cannot be created or opened for writing
    WriteFailed,  // a write, the close or the rename failed (a full disk, an I/O error)
  };
  FileError(Kind kind, const std::string &message) : Error(message), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

// The file's type in words ("a folder", "a character device", "a FIFO", ...), from st_mode.
std::string file_type_name(mode_t mode);

// The whole of a regular file of at most `max_bytes` bytes. Throws FileError.
std::string read_regular_file(const std::string &path, const std::string &what, size_t max_bytes);

// Where writing `path` goes: `target` is the file that is written (symlinks resolved, the
// folder made absolute); `through` is true for a character device or FIFO (written in place,
// never replaced); `exists` tells whether `target` exists now. Throws FileError for what
// cannot be written (a folder, block device, socket; a folder that does not exist or is not
// writable; a file that is not writable). `replacing`: the file will be replaced atomically,
// so its folder must be writable too (write_file_replacing).
struct OutputTarget {
  std::string target;
  bool through = false;
  bool exists = false;
  dev_t dev = 0;
  ino_t ino = 0;
};
OutputTarget resolve_output(const std::string &path, const std::string &what, bool replacing = false);

// True when writing `a` and `b` would write the same regular file (or new path): resolved
// paths, and device and inode where both exist. A character device or FIFO is never "the
// same" (two writers of /dev/null lose nothing).
bool same_output_file(const std::string &a, const std::string &b);

// Writes `data` as the whole of `path`: a regular file or new path atomically (a temporary
// file in the target's folder, then rename() over the target, which keeps its permissions),
// a device or FIFO through. Throws FileError.
void write_file_replacing(const std::string &path, const std::string &what, const std::string &data);

// A file written piece by piece (a log, a truth file): opened truncated (a device or FIFO
// written through; a FIFO without a reader is an error, not a wait), every write checked,
// close() checks the close. Not copyable.
class OutputFile {
 public:
  OutputFile() = default;
  ~OutputFile();
  OutputFile(const OutputFile &) = delete;
  OutputFile &operator=(const OutputFile &) = delete;

  void open(const std::string &path, const std::string &what);  // throws FileError
  bool is_open() const { return fd_ >= 0; }
  void write(const char *data, size_t size);                    // throws FileError
  void write(const std::string &s) { write(s.data(), s.size()); }
  void close();                                                  // throws FileError
  void close_quietly() noexcept;                                 // after an error already reported
  const std::string &path() const { return path_; }

 private:
  int fd_ = -1;
  std::string path_, what_;
};

// At most `max` characters of `text` (then "..."), one line: for quoting input in errors.
std::string excerpt(const std::string &text, size_t max = 60);

}  // namespace uwar::io
