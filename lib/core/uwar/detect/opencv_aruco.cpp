#include "uwar/detect/opencv_aruco.hpp"

namespace uwar::detect::cvaruco {

#if UWAR_OPENCV_ARUCO_DETECTOR

DictionaryPtr predefined_dictionary(int dict) { return cv::makePtr<Dictionary>(cv::aruco::getPredefinedDictionary(dict)); }

void draw_marker(const Dictionary &dict, int id, int side, cv::Mat &out, int border_bits) {
  dict.generateImageMarker(id, side, out, border_bits);
}

Detector::Detector(DictionaryPtr dict, const Parameters &params)
    : dict_(std::move(dict)), settings_(params), detector_(*dict_, params) {}

void Detector::set_parameters(const Parameters &params) {
  settings_ = params;
  detector_.setDetectorParameters(params);
}

void Detector::detect(const cv::Mat &gray, Corners &corners, std::vector<int> &ids, Corners &rejected) {
  detector_.detectMarkers(gray, corners, ids, rejected);
}

#else

DictionaryPtr predefined_dictionary(int dict) { return cv::aruco::getPredefinedDictionary(dict); }

void draw_marker(const Dictionary &dict, int id, int side, cv::Mat &out, int border_bits) {
  dict.drawMarker(id, side, out, border_bits);
}

Detector::Detector(DictionaryPtr dict, const Parameters &params)
    : dict_(std::move(dict)), settings_(params), working_(cv::makePtr<Parameters>(params)) {}

void Detector::set_parameters(const Parameters &params) { settings_ = params; }

void Detector::detect(const cv::Mat &gray, Corners &corners, std::vector<int> &ids, Corners &rejected) {
  *working_ = settings_;  // detectMarkers writes into its parameters
  cv::aruco::detectMarkers(gray, dict_, corners, ids, working_, rejected);
}

#endif

}  // namespace uwar::detect::cvaruco
