// OpenCV's ArUco detector (classic, and its ARUco3 fast mode) behind uwar's interface.
#pragma once

#include <string>

#include "uwar/detect/detector.hpp"
#include "uwar/detect/marker_bits.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/marker.hpp"

namespace uwar::detect {

// OpenCV's defaults with ARUco3 switched on. The downscaling is what makes ARUco3 fast:
// a marker of min_marker_length_ratio x the longer image side is detected after the
// image is shrunk so that this marker becomes min_side_length_canonical pixels wide.
cv::aruco::DetectorParameters aruco3_parameters(float min_marker_length_ratio = 0.05f,
                                                int min_side_length_canonical = 32);

// Why OpenCV 4.6's ARUco3 mode cannot run on a width x height frame with these parameters
// (no pyramid level, or a contour-search image of no pixel: an assertion), or ""
// when it can, and always "" without useAruco3Detection and on frames ArucoDetector skips
// (shorter than 16 px: no marker, OpenCV not called). The same arithmetic as
// cv::aruco::detectMarkers (equations (1) and (2) of Romero-Ramirez et al. 2018).
std::string aruco3_frame_problem(const cv::aruco::DetectorParameters &p, int width, int height);

class ArucoDetector final : public MarkerDetector {
 public:
  ArucoDetector(cv::Ptr<cv::aruco::Dictionary> dict, const cv::aruco::DetectorParameters &params);
  void detect(const cv::Mat &gray, Markers &out) override;
  // OpenCV's rejectedImgPoints of the last detect(), in its corner order.
  const std::vector<Quad> &rejected() const override { return rejected_quads_; }

  const cv::aruco::DetectorParameters &parameters() const { return opencv_.parameters(); }

 private:
  cvaruco::Detector opencv_;
  MarkerDecoder decoder_;
  cvaruco::Corners corners_, rejected_;
  std::vector<int> ids_;
  std::vector<Quad> rejected_quads_;
};

}  // namespace uwar::detect
