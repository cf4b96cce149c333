// uwar's own reader for the small settings files its elements take: camera calibrations,
// boards, dictionaries and detector parameters, in the three forms OpenCV's FileStorage
// writes (YAML "%YAML:1.0", JSON, XML <opencv_storage>) and the plain YAML people and ROS
// write. It replaces cv::FileStorage for these files, whose 4.6 parser could hang, crash or
// allocate gigabytes on malformed input (docs/reliability.md, "Fuzzing").
//
// What it reads is a tree of maps, sequences and scalars:
//  - YAML: block maps and sequences (also "- " entries at their key's indentation), flow
//    [..] and {..} over several lines, plain / 'single' / "double" quoted scalars, comments,
//    tags (!!opencv-matrix), one document ("%YAML" directives, "---", "...").
//    Not supported, refused with the line: anchors and aliases, block scalars (| and >),
//    multi-line plain or quoted scalars, complex keys, tabs in indentation.
//  - JSON: as YAML flow style (JSON is that, nearly).
//  - XML: OpenCV's layout; elements holding elements are maps (sequences when every child is
//    <_>), text is a scalar or, with several whitespace-separated tokens, a sequence of them;
//    type_id="..." is the node's type. No DTDs, CDATA or processing instructions after the
//    declaration.
// Every error is a uwar::Error "WHAT 'PATH': line N: why". Input is bounded (size, nesting),
// so no file makes the reader run long or allocate much.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace uwar::io {

struct StorageNode {
  enum class Kind { Empty, Scalar, Sequence, Map };
  Kind kind = Kind::Empty;
  std::string text;   // Scalar: quotes removed, escapes resolved
  bool quoted = false;  // Scalar written in quotes: a string, never a number
  std::string type;   // "opencv-matrix" from !!opencv-matrix, type_id="..." or a "type_id" key
  int line = 0;       // where the node starts
  std::vector<StorageNode> items;                          // Sequence
  std::vector<std::pair<std::string, StorageNode>> fields;  // Map, in file order, keys unique

  bool is_map() const { return kind == Kind::Map; }
  bool is_sequence() const { return kind == Kind::Sequence; }
  bool is_scalar() const { return kind == Kind::Scalar; }
  // The map's field `key`, or nullptr (also when this is not a map).
  const StorageNode *find(const std::string &key) const;
  // An unquoted scalar that is a finite number (strtod syntax, the whole text).
  bool number(double *out) const;
  // An unquoted scalar that is a whole number in [min, max].
  bool integer(long long *out, long long min, long long max) const;
};

// Reads the file at `path`; `what` names its kind in errors ("board file").
StorageNode read_storage_file(const std::string &path, const std::string &what);
// The same on text already read (`path` only names it in errors).
StorageNode parse_storage_text(const std::string &text, const std::string &path, const std::string &what);

// Files larger than this are refused: no settings file of uwar's is near it.
constexpr size_t kMaxStorageFileBytes = 8u << 20;
// Deeper nesting is refused (a board file needs 5 levels).
constexpr int kMaxStorageDepth = 64;
// More values (or YAML lines) are refused: memory stays a few tens of MB whatever the file
// (a dictionary of 1000 markers has about 1000 of each).
constexpr size_t kMaxStorageValues = 300000;

// text cut to 40 characters, for error messages.
std::string shown(const std::string &text);

}  // namespace uwar::io
