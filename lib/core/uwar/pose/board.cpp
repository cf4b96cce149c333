#include "uwar/pose/board.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <sstream>

#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/io/storage_file.hpp"
#include "uwar/error.hpp"

namespace uwar::pose {

namespace {

std::string trim(const std::string &s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

bool check_planar(const Board &b) {
  for (const auto &m : b.markers)
    for (const auto &c : m.second)
      if (std::abs(c.z) > 1e-9f) return false;
  return true;
}

std::string text_of(const io::StorageNode &n, const std::string &path, const std::string &where, const char *key) {
  if (!n.is_scalar())
    throw Error("board file '" + path + "': line " + std::to_string(n.line) + ": " + where + ": '" + key +
                "' must be one word or a quoted text");
  return n.text;
}

Board read_board(const io::StorageNode &node, const std::string &path, const std::string &entry) {
  auto fail = [&](int line, const std::string &why) {
    throw Error("board file '" + path + "': line " + std::to_string(line) + ": " + why);
  };
  if (!node.is_map()) fail(node.line, entry + " must be a map with a 'markers' list");
  Board b;
  if (const io::StorageNode *n = node.find("name")) b.name = text_of(*n, path, entry, "name");
  const std::string where = b.name.empty() ? entry : entry + " ('" + io::shown(b.name) + "')";
  if (const io::StorageNode *n = node.find("dictionary")) {
    b.family = text_of(*n, path, where, "dictionary");
    check_family_name(b.family, "board file '" + path + "': line " + std::to_string(n->line) + ": " + where);
  }
  const io::StorageNode *markers = node.find("markers");
  if (!markers || !markers->is_sequence() || markers->items.empty())
    fail(markers ? markers->line : node.line, where + " has no 'markers' list");
  int index = 0;
  for (const io::StorageNode &m : markers->items) {
    const std::string at = where + " marker " + std::to_string(index++);
    const io::StorageNode *id_node = m.find("id");
    long long id = 0;
    if (!id_node) fail(m.line, at + ": missing integer 'id' (0.." + std::to_string(INT_MAX) + ")");
    if (!id_node->integer(&id, 0, INT_MAX))
      fail(id_node->line, at + ": 'id' must be an integer 0.." + std::to_string(INT_MAX) + ", not '" +
                              io::shown(id_node->text) + "'");
    const std::string named = at + " (id " + std::to_string(id) + ")";
    const io::StorageNode *corners = m.find("corners");
    if (!corners || !corners->is_sequence() || corners->items.size() != 4)
      fail(corners ? corners->line : m.line, named + ": 'corners' must list 4 corners");
    std::array<cv::Point3f, 4> c;
    for (int k = 0; k < 4; ++k) {
      const io::StorageNode &p = corners->items[k];
      if (!p.is_sequence() || (p.items.size() != 3 && p.items.size() != 2))
        fail(p.line, named + ": corner " + std::to_string(k) + " must be [x, y, z] in metres");
      double v[3] = {0, 0, 0};
      for (size_t j = 0; j < p.items.size(); ++j)
        if (!p.items[j].number(&v[j]))
          fail(p.line, named + ": corners must be finite numbers (metres); corner " + std::to_string(k) + " has '" +
                           io::shown(p.items[j].text) + "'" + (p.items[j].quoted ? " (quoted: a text)" : ""));
      c[k] = cv::Point3f((float) v[0], (float) v[1], (float) v[2]);
      if (!std::isfinite(c[k].x) || !std::isfinite(c[k].y) || !std::isfinite(c[k].z))  // beyond float's range
        fail(p.line, named + ": corners must be finite numbers (metres) within float's range");
    }
    if (cv::norm(c[1] - c[0]) <= 0 || cv::norm(c[2] - c[1]) <= 0) fail(m.line, named + ": degenerate corners");
    // A marker is a convex quadrilateral: at every corner the outline turns the same way and
    // never goes straight on (three corners on a line, crossed or concave edges would give a
    // homography and pose from a shape no printed marker has).
    double longest = 0;
    for (int k = 0; k < 4; ++k) longest = std::max(longest, (double) cv::norm(c[(k + 1) % 4] - c[k]));
    cv::Point3d first;
    for (int k = 0; k < 4; ++k) {
      const cv::Point3d e0 = cv::Point3d(c[(k + 1) % 4]) - cv::Point3d(c[k]);
      const cv::Point3d e1 = cv::Point3d(c[(k + 2) % 4]) - cv::Point3d(c[(k + 1) % 4]);
      const cv::Point3d turn = e0.cross(e1);
      if (k == 0) first = turn;
      if (cv::norm(turn) <= 1e-6 * longest * longest || turn.dot(first) <= 0)
        fail(m.line, named + ": degenerate corners: not a convex quadrilateral (three corners on a line, "
                             "crossed or concave edges); list them around the marker: top-left, top-right, "
                             "bottom-right, bottom-left");
    }
    if (!b.markers.emplace((int) id, c).second) fail(m.line, where + ": id " + std::to_string(id) + " listed twice");
  }
  b.planar = check_planar(b);
  check_ids_in_family(b, "board file '" + path + "': " + where);
  return b;
}

}  // namespace

int family_size(const std::string &family) {
  if (detect::is_aruco_dictionary_name(family)) return detect::aruco_dictionary(family)->bytesList.rows;
  return detect::native_family_size(family);
}

void check_family_name(const std::string &family, const std::string &where) {
  if (family.empty() || detect::is_aruco_dictionary_name(family) || detect::AprilTagFamily::is_native_name(family))
    return;
  for (const char *ext : {".yml", ".yaml", ".xml", ".json"}) {
    const size_t n = std::char_traits<char>::length(ext);
    if (family.size() > n && family.compare(family.size() - n, n, ext) == 0) return;  // a dictionary file's
  }
  std::string known;
  for (const auto &n : detect::aruco_dictionary_names()) known += n + ", ";
  for (const auto &n : detect::AprilTagFamily::native_names()) known += n + ", ";
  throw Error(where + ": unknown dictionary '" + io::shown(family) + "' (known: " + known +
              "or a dictionary file's name such as custom.yml; empty = any)");
}

void check_ids_in_family(const Board &b, const std::string &where) {
  if (b.markers.empty() || b.family.empty()) return;
  const int size = family_size(b.family);
  const int last = b.markers.rbegin()->first;  // ids are the map's keys, in order
  if (size < 0 || last < size) return;
  std::string beyond;
  int n = 0;
  for (auto it = b.markers.lower_bound(size); it != b.markers.end(); ++it, ++n)
    if (n < 4) beyond += (beyond.empty() ? "" : ", ") + std::to_string(it->first);
  if (n > 4) beyond += ", ... (" + std::to_string(n) + " in all)";
  throw Error(where + ": id" + (n > 1 ? "s " : " ") + beyond + " beyond " + b.family + ", whose ids are 0-" +
              std::to_string(size - 1) + ": such markers are never detected");
}

Board grid_board(const std::string &name, int columns, int rows, double length, double separation,
                 int first_id, const std::string &family) {
  if (columns < 1 || rows < 1) throw Error("board '" + name + "': columns and rows must be at least 1");
  if (!(length > 0)) throw Error("board '" + name + "': marker length must be positive");
  if (!(separation >= 0)) throw Error("board '" + name + "': separation must not be negative");
  if (first_id < 0) throw Error("board '" + name + "': first id must not be negative");
  Board b;
  b.name = name;
  b.family = family;
  const double pitch = length + separation;
  const double w = columns * length + (columns - 1) * separation, h = rows * length + (rows - 1) * separation;
  int id = first_id;
  if ((long long) first_id + (long long) columns * rows - 1 > INT_MAX)
    throw Error("board '" + name + "': ids from " + std::to_string(first_id) + " run past " + std::to_string(INT_MAX));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < columns; ++c) {
      const float x0 = (float) (-w / 2 + c * pitch), y0 = (float) (h / 2 - r * pitch);
      const float x1 = (float) (x0 + length), y1 = (float) (y0 - length);
      b.markers[id++] = {cv::Point3f(x0, y0, 0), cv::Point3f(x1, y0, 0), cv::Point3f(x1, y1, 0),
                         cv::Point3f(x0, y1, 0)};
    }
  check_ids_in_family(b, "board '" + name + "'");
  return b;
}

Board preset_board(const std::string &name) {
  if (name == "baiae") return grid_board("baiae", 3, 3, 0.19, 0.05, 0, "DICT_6X6_50");
  if (name == "sheet") return grid_board("sheet", 3, 2, 0.07, 0.01, 0, "");
  throw Error("unknown board preset '" + name + "' (expected baiae or sheet)");
}

std::vector<Board> load_board_file(const std::string &path) {
  const io::StorageNode root = io::read_storage_file(path, "board file");
  if (!root.is_map()) throw Error("board file '" + path + "': expected 'markers:' or 'boards:' at the top level");
  std::vector<Board> out;
  if (const io::StorageNode *boards = root.find("boards")) {
    if (!boards->is_sequence() || boards->items.empty())
      throw Error("board file '" + path + "': line " + std::to_string(boards->line) + ": 'boards' must be a list of boards");
    int i = 0;
    for (const io::StorageNode &b : boards->items) {
      out.push_back(read_board(b, path, "board " + std::to_string(i)));
      if (out.back().name.empty()) out.back().name = "board" + std::to_string(i);
      ++i;
    }
  } else {
    out.push_back(read_board(root, path, "the board"));
    if (out.back().name.empty()) out.back().name = path;
  }
  return out;
}

std::map<int, double> parse_marker_lengths(const std::string &text) {
  std::map<int, double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const std::string t = trim(item);
    if (t.empty()) continue;
    const auto colon = t.find(':');
    char *end = nullptr;
    const std::string id_s = colon == std::string::npos ? "" : trim(t.substr(0, colon));
    const std::string len_s = colon == std::string::npos ? "" : trim(t.substr(colon + 1));
    const long id = id_s.empty() ? -1 : std::strtol(id_s.c_str(), &end, 10);
    if (id_s.empty() || *end != '\0' || id < 0 || id > INT_MAX)
      throw Error("marker-lengths: entry '" + t + "' is not 'id:length' with an integer id in 0.." +
                  std::to_string(INT_MAX));
    const double len = len_s.empty() ? 0 : std::strtod(len_s.c_str(), &end);
    if (len_s.empty() || *end != '\0' || !(len > 0) || !std::isfinite(len))
      throw Error("marker-lengths: entry '" + t + "' needs a positive length in metres");
    out[(int) id] = len;
  }
  return out;
}

}  // namespace uwar::pose
