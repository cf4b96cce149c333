// cv::aruco::DetectorParameters as uwar exposes it: one table of the fields, each with its
// key in OpenCV's parameter files (detector_params.yml), the arucodetect property that sets
// it and the range both must keep; and the reader of those files.
#pragma once

#include <string>
#include <variant>
#include <vector>

#include "uwar/detect/opencv_aruco.hpp"

namespace uwar::detect {

struct ArucoParameter {
  using Params = cv::aruco::DetectorParameters;
  const char *key;       // as in OpenCV's files (DetectorParameters::readDetectorParameters)
  const char *property;  // arucodetect's property, or nullptr when it has none of its own
  const char *blurb;
  std::variant<int Params::*, double Params::*, float Params::*, bool Params::*> field;
  double min, max;  // inclusive; OpenCV's defaults are inside
};

// Every field OpenCV 4.6 reads from a parameters file, in its order.
const std::vector<ArucoParameter> &aruco_parameters();

// Reads an OpenCV detector parameters file (YAML/XML/JSON, like OpenCV's
// detector_params.yml) over params: every key it knows is checked against its range and
// type. Keys that are not parameters (OpenCV's sample holds a few, e.g.
// adaptiveThreshWinSize) are left alone and returned, for the caller to warn about. Throws
// uwar::Error naming the file, the line and the key for a malformed file or value, or a
// file with no parameter in it.
std::vector<std::string> load_detector_parameters(const std::string &path, cv::aruco::DetectorParameters &params);

}  // namespace uwar::detect
