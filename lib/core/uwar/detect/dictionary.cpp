#include "uwar/detect/dictionary.hpp"

#include <cstdlib>
#include <utility>

#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/io/storage_file.hpp"

namespace uwar::detect {
namespace {

// Name tables here and elsewhere in uwar-core are never destroyed: a streaming thread still
// running while the process exits must not read a table destroyed by the exit handlers
// (ThreadSanitizer saw exactly that).
const std::vector<std::pair<std::string, int>> &table() {
  static const auto &t = *new std::vector<std::pair<std::string, int>>{
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},       {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},     {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},       {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},     {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},       {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},     {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},       {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},     {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
      {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
      {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
      {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
      {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
  };
  return t;
}

std::string joined_names() {
  std::string s;
  for (const auto &n : aruco_dictionary_names()) s += (s.empty() ? "" : ", ") + n;
  return s;
}

}  // namespace

const std::vector<std::string> &aruco_dictionary_names() {
  static const auto &names = *new std::vector<std::string>([] {
    std::vector<std::string> v;
    for (const auto &e : table()) v.push_back(e.first);
    return v;
  }());
  return names;
}

bool is_aruco_dictionary_name(const std::string &name) {
  for (const auto &e : table())
    if (e.first == name) return true;
  return false;
}

cv::Ptr<cv::aruco::Dictionary> aruco_dictionary(const std::string &name) {
  for (const auto &e : table())
    if (e.first == name) return cvaruco::predefined_dictionary(e.second);
  throw Error("unknown dictionary '" + name + "' (known: " + joined_names() + ")");
}

cv::Ptr<cv::aruco::Dictionary> load_aruco_dictionary(const std::string &path) {
  const io::StorageNode root = io::read_storage_file(path, "dictionary file");
  auto fail = [&](int line, const std::string &why) {
    throw Error("dictionary file '" + path + "': line " + std::to_string(line) + ": " + why);
  };
  if (!root.is_map()) fail(root.line, "expected nmarkers, markersize and marker_0 ... at the top level");
  auto integer = [&](const char *key, long long min, long long max, long long fallback) {
    const io::StorageNode *n = root.find(key);
    if (!n) {
      if (fallback >= 0) return fallback;
      fail(root.line, std::string("lacks '") + key + "'");
    }
    long long v;
    if (!n->integer(&v, min, max))
      fail(n->line, std::string(key) + ": '" + io::shown(n->text) + "' is not an integer in " + std::to_string(min) + ".." +
                        std::to_string(max));
    return v;
  };
  const int nmarkers = (int) integer("nmarkers", 1, 100000, -1);
  const int markersize = (int) integer("markersize", 2, 16, -1);
  const int correction = (int) integer("maxCorrectionBits", 0, markersize * markersize, 0);
  const int bits = markersize * markersize;
  // One pass over the keys (not a lookup per marker): a file may list 100000 markers.
  std::vector<const io::StorageNode *> codes(nmarkers, nullptr);
  for (const auto &[key, value] : root.fields) {
    if (key.compare(0, 7, "marker_") != 0) continue;
    char *end = nullptr;
    const long i = std::strtol(key.c_str() + 7, &end, 10);
    if (key.size() == 7 || *end || i < 0 || i >= nmarkers || key != "marker_" + std::to_string(i))
      fail(value.line, "'" + io::shown(key) + "' is not marker_0 .. marker_" + std::to_string(nmarkers - 1) + " (nmarkers is " +
                           std::to_string(nmarkers) + ")");
    codes[i] = &value;
  }
  cv::Mat bytes;
  cv::Mat m(markersize, markersize, CV_8UC1);
  for (int i = 0; i < nmarkers; ++i) {
    const std::string key = "marker_" + std::to_string(i);
    const io::StorageNode *code = codes[i];
    if (!code) fail(root.line, "lacks '" + key + "' (nmarkers is " + std::to_string(nmarkers) + ")");
    if (!code->is_scalar() || (int) code->text.size() != bits)
      fail(code->line, "'" + key + "' has " + std::to_string(code->is_scalar() ? code->text.size() : 0) +
                           " bits, expected " + std::to_string(bits) + " (markersize " + std::to_string(markersize) + " squared)");
    for (int k = 0; k < bits; ++k) {
      const char c = code->text[k];
      if (c != '0' && c != '1') fail(code->line, "'" + key + "' holds a character other than 0/1");
      m.data[k] = (uint8_t) (c - '0');
    }
    bytes.push_back(cv::aruco::Dictionary::getByteListFromBits(m));
  }
  return cv::makePtr<cv::aruco::Dictionary>(bytes, markersize, correction);
}

cv::Ptr<cv::aruco::Dictionary> resolve_aruco_dictionary(const std::string &name,
                                                        const std::string &file,
                                                        std::string *family) {
  if (!file.empty()) {
    auto d = load_aruco_dictionary(file);
    if (family) *family = file.substr(file.find_last_of('/') + 1);
    return d;
  }
  auto d = aruco_dictionary(name);
  if (family) *family = name;
  return d;
}

}  // namespace uwar::detect
