// The one door to OpenCV's ArUco API. OpenCV 4.6 has it in the contrib module aruco
// (cv::aruco::detectMarkers and friends, dictionaries and parameters behind cv::Ptr); 4.7 moved
// it to objdetect as cv::aruco::ArucoDetector and value types, and dropped the free functions
// and DetectorParameters::create(). Everything in uwar that detects, draws or looks up markers
// with OpenCV calls these, so the rest of the code is the same on both.
#pragma once

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/version.hpp>

#if CV_VERSION_MAJOR > 4 || (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR >= 7)
#define UWAR_OPENCV_ARUCO_DETECTOR 1
#include <opencv2/objdetect/aruco_detector.hpp>
#else
#define UWAR_OPENCV_ARUCO_DETECTOR 0
#include <opencv2/aruco.hpp>
#endif

namespace uwar::detect::cvaruco {

// The same field names in both APIs (DetectorParameters, Dictionary::bytesList/markerSize/
// maxCorrectionBits); uwar holds dictionaries behind a cv::Ptr either way.
using Parameters = cv::aruco::DetectorParameters;
using Dictionary = cv::aruco::Dictionary;
using DictionaryPtr = cv::Ptr<cv::aruco::Dictionary>;
using Corners = std::vector<std::vector<cv::Point2f>>;

// One of OpenCV's predefined dictionaries by its cv::aruco::DICT_* value.
DictionaryPtr predefined_dictionary(int dict);

// The marker's image: side x side pixels, border_bits black cells around its code.
void draw_marker(const Dictionary &dict, int id, int side, cv::Mat &out, int border_bits = 1);

// OpenCV's detection with one dictionary and a set of parameters. Holds what OpenCV needs
// between calls (4.6 writes into its parameters: they are copied from the settings on every
// detect()).
class Detector {
 public:
  Detector(DictionaryPtr dict, const Parameters &params);
  void set_parameters(const Parameters &params);
  const Parameters &parameters() const { return settings_; }
  // Corners clockwise from the marker's top-left; rejected: candidates not decoded.
  void detect(const cv::Mat &gray, Corners &corners, std::vector<int> &ids, Corners &rejected);

 private:
  DictionaryPtr dict_;
  Parameters settings_;
#if UWAR_OPENCV_ARUCO_DETECTOR
  cv::aruco::ArucoDetector detector_;
#else
  cv::Ptr<Parameters> working_;
#endif
};

}  // namespace uwar::detect::cvaruco
