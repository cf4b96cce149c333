// Marker dictionaries by name or file: OpenCV's predefined ArUco dictionaries and
// OpenCV's custom dictionary YAML.
#pragma once

#include <string>
#include <vector>

#include "uwar/detect/opencv_aruco.hpp"

namespace uwar::detect {

// "DICT_4X4_50" ... "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_16h5",
// "DICT_APRILTAG_25h9", "DICT_APRILTAG_36h10", "DICT_APRILTAG_36h11".
const std::vector<std::string> &aruco_dictionary_names();
bool is_aruco_dictionary_name(const std::string &name);

// A predefined dictionary; throws uwar::Error naming the valid names when unknown.
cv::Ptr<cv::aruco::Dictionary> aruco_dictionary(const std::string &name);

// OpenCV's custom dictionary file (nmarkers, markersize, maxCorrectionBits, marker_0 ...),
// YAML/XML/JSON read with uwar/io/storage_file.hpp; throws uwar::Error naming the file, the
// line and what is wrong with it.
cv::Ptr<cv::aruco::Dictionary> load_aruco_dictionary(const std::string &path);

// The dictionary a detector's settings name: the file when one is given, else the name.
// *family receives the name markers are reported under (the name, or the file's base name).
cv::Ptr<cv::aruco::Dictionary> resolve_aruco_dictionary(const std::string &name,
                                                        const std::string &file,
                                                        std::string *family);

}  // namespace uwar::detect
