#include "uwar/aruco_detector.hpp"

#include <cmath>

namespace uwar {

cv::aruco::DetectorParameters aruco3_parameters(float min_marker_length_ratio,
                                                int min_side_length_canonical) {
  cv::aruco::DetectorParameters p;
  p.useAruco3Detection = true;
  p.minMarkerLengthRatioOriginalImg = min_marker_length_ratio;
  p.minSideLengthCanonicalImg = min_side_length_canonical;
  return p;
}

std::string aruco3_frame_problem(const cv::aruco::DetectorParameters &p, int width, int height) {
  if (!p.useAruco3Detection || width <= 0 || height <= 0) return "";
  /* As detectMarkers computes them, in float. */
  const float side = (float) p.minSideLengthCanonicalImg;
  const float fxfy = side / (side + std::max(width, height) * p.minMarkerLengthRatioOriginalImg);
  const float img_area = static_cast<float>(height * width);
  const float min_area_marker = side * side;
  const int num_levels = static_cast<int>(std::log2(img_area / min_area_marker) / 2.f);
  const int closest = cvRound(std::log2(img_area / (img_area * fxfy * fxfy)) / 2.f);
  if (num_levels >= 0 && closest <= num_levels) return "";
  const std::string what = "min-side-length-canonical " + std::to_string(p.minSideLengthCanonicalImg) +
                           " does not fit a " + std::to_string(width) + "x" + std::to_string(height) + " frame";
  if (num_levels < 0) return what + " (the frame is smaller than the canonical image): lower it";
  return what + " at min-marker-length-ratio " + cv::format("%g", p.minMarkerLengthRatioOriginalImg) +
         " (OpenCV's ARUco3 would read pyramid level " + std::to_string(closest) + " of " +
         std::to_string(num_levels + 1) + "): lower min-side-length-canonical or min-marker-length-ratio";
}

ArucoDetector::ArucoDetector(cv::Ptr<cv::aruco::Dictionary> dict,
                             const cv::aruco::DetectorParameters &params)
    : dict_(dict), settings_(params), working_(cv::aruco::DetectorParameters::create()),
      decoder_(dict, DecodeParams{}) {}

void ArucoDetector::detect(const cv::Mat &gray, Markers &out) {
  out.clear();
  // No marker with its quiet zone fits in less than 16 px, and OpenCV 4.6's ARUco3 throws
  // in buildPyramid on frames of 16x16 px or less (found by tests/fuzz/fuzz_detect_image).
  if (gray.cols < 16 || gray.rows < 16 || std::max(gray.cols, gray.rows) <= 16) return;
  *working_ = settings_;
  ids_.clear();
  cv::aruco::detectMarkers(gray, dict_, corners_, ids_, working_, rejected_);
  out.reserve(ids_.size());
  for (size_t i = 0; i < ids_.size(); ++i) {
    Marker m;
    m.id = ids_[i];
    for (int k = 0; k < 4; ++k) m.corners[k] = corners_[i][k];
    Decoded d;
    decoder_.measure(gray, m.corners, m.id, d);
    m.hamming = d.hamming;
    m.confidence = d.margin;
    out.push_back(m);
  }
}

}  // namespace uwar
