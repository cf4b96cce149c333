#include "uwar/dictionary.hpp"

#include <utility>

#include "uwar/marker.hpp"
#include "uwar/text_file.hpp"

namespace uwar {
namespace {

using cv::aruco::PREDEFINED_DICTIONARY_NAME;

// Name tables here and elsewhere in uwar-core are never destroyed: a streaming thread still
// running while the process exits must not read a table destroyed by the exit handlers
// (ThreadSanitizer saw exactly that).
const std::vector<std::pair<std::string, PREDEFINED_DICTIONARY_NAME>> &table() {
  static const auto &t = *new std::vector<std::pair<std::string, PREDEFINED_DICTIONARY_NAME>>{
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
    if (e.first == name) return cv::aruco::getPredefinedDictionary(e.second);
  throw Error("unknown dictionary '" + name + "' (known: " + joined_names() + ")");
}

cv::Ptr<cv::aruco::Dictionary> load_aruco_dictionary(const std::string &path) {
  cv::FileStorage fs;
  check_file_storage_text(path, "dictionary file");
  try {
    if (!fs.open(path, cv::FileStorage::READ))
      throw Error("dictionary file '" + path + "' cannot be opened");
  } catch (const cv::Exception &e) {
    throw Error("dictionary file '" + path + "' is not a valid OpenCV FileStorage file: " + e.msg);
  } catch (const Error &) {
    throw;
  } catch (const std::exception &e) {  // OpenCV 4.6's parser throws std::length_error on some binary input
    throw Error("dictionary file '" + path + "' is not a valid OpenCV FileStorage file: " + e.what());
  }
  const cv::FileNode root = fs.root();
  int nmarkers = 0, markersize = 0, correction = 0;
  try {
    if (root["nmarkers"].empty() || root["markersize"].empty())
      throw Error("dictionary file '" + path + "' lacks 'nmarkers' or 'markersize'");
    root["nmarkers"] >> nmarkers;
    root["markersize"] >> markersize;
    if (!root["maxCorrectionBits"].empty()) root["maxCorrectionBits"] >> correction;
    if (nmarkers <= 0 || nmarkers > 100000 || markersize < 2 || markersize > 16)
      throw Error("dictionary file '" + path + "': nmarkers " + std::to_string(nmarkers) +
                  " or markersize " + std::to_string(markersize) + " out of range");
    cv::Mat bytes;
    for (int i = 0; i < nmarkers; ++i) {
      const std::string key = "marker_" + std::to_string(i);
      std::string bits;
      if (root[key].empty()) throw Error("dictionary file '" + path + "' lacks '" + key + "'");
      root[key] >> bits;
      if (static_cast<int>(bits.size()) != markersize * markersize)
        throw Error("dictionary file '" + path + "': '" + key + "' has " +
                    std::to_string(bits.size()) + " bits, expected " +
                    std::to_string(markersize * markersize));
      cv::Mat m(markersize, markersize, CV_8UC1);
      for (int k = 0; k < markersize * markersize; ++k) {
        if (bits[k] != '0' && bits[k] != '1')
          throw Error("dictionary file '" + path + "': '" + key + "' holds a character other than 0/1");
        m.data[k] = static_cast<uint8_t>(bits[k] - '0');
      }
      bytes.push_back(cv::aruco::Dictionary::getByteListFromBits(m));
    }
    return cv::makePtr<cv::aruco::Dictionary>(bytes, markersize, correction);
  } catch (const cv::Exception &e) {
    throw Error("dictionary file '" + path + "' is malformed: " + e.msg);
  } catch (const Error &) {
    throw;
  } catch (const std::exception &e) {  // OpenCV 4.6's parser throws std::length_error on some binary input
    throw Error("dictionary file '" + path + "' is malformed: " + e.what());
  }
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

void load_detector_parameters(const std::string &path, cv::aruco::DetectorParameters &params) {
  cv::FileStorage fs;
  check_file_storage_text(path, "parameters file");
  try {
    if (!fs.open(path, cv::FileStorage::READ))
      throw Error("parameters file '" + path + "' cannot be opened");
    cv::aruco::DetectorParameters p = params;
    if (fs.root().empty() || !fs.root().isMap() || fs.root().size() == 0)
      throw Error("parameters file '" + path + "' holds no parameters");
    if (!p.readDetectorParameters(fs.root()))
      throw Error("parameters file '" + path + "' holds no detector parameters");
    params = p;
  } catch (const cv::Exception &e) {
    throw Error("parameters file '" + path + "' is malformed: " + e.msg);
  } catch (const Error &) {
    throw;
  } catch (const std::exception &e) {  // OpenCV 4.6's parser throws std::length_error on some binary input
    throw Error("parameters file '" + path + "' is malformed: " + e.what());
  }
}

}  // namespace uwar
