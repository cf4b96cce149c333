#include "uwar/detect/aruco_detector.hpp"

#include <cmath>

namespace uwar::detect {

cv::aruco::DetectorParameters aruco3_parameters(float min_marker_length_ratio,
                                                int min_side_length_canonical) {
  cv::aruco::DetectorParameters p;
  p.useAruco3Detection = true;
  p.minMarkerLengthRatioOriginalImg = min_marker_length_ratio;
  p.minSideLengthCanonicalImg = min_side_length_canonical;
  return p;
}

namespace {

// No marker with its quiet zone fits in less than 16 px, and OpenCV 4.6's ARUco3 throws
// in buildPyramid on frames of 16x16 px or less (found by tests/fuzz/fuzz_detect_image):
// detect() returns no marker on these without calling OpenCV.
bool too_small(int cols, int rows) { return cols < 16 || rows < 16 || std::max(cols, rows) <= 16; }

}  // namespace

std::string aruco3_frame_problem(const cv::aruco::DetectorParameters &p, int width, int height) {
  if (!p.useAruco3Detection || width <= 0 || height <= 0 || too_small(width, height)) return "";
  /* As detectMarkers computes them, in float: the pyramid's levels (equation (1)) and the
   * size of the image contours are searched in (equation (2)). Measured against OpenCV 4.6
   * on 1,776 size x setting cases (37 sizes, 8 canonical sides, 6 ratios): it throws
   * exactly when there is no level or that image has a side below one pixel. */
  const float side = (float) p.minSideLengthCanonicalImg;
  const float fxfy = side / (side + std::max(width, height) * p.minMarkerLengthRatioOriginalImg);
  const float img_area = static_cast<float>(height * width);
  const int num_levels = static_cast<int>(std::log2(img_area / (side * side)) / 2.f);
  const int seg_w = cvRound(width * fxfy), seg_h = cvRound(height * fxfy);
  const std::string what = "min-side-length-canonical " + std::to_string(p.minSideLengthCanonicalImg) +
                           " does not fit a " + std::to_string(width) + "x" + std::to_string(height) + " frame";
  if (num_levels < 0)
    return what + " (the frame's area is below the canonical image's; OpenCV's ARUco3 would fail): lower it";
  if (seg_w < 1 || seg_h < 1)
    return what + " at min-marker-length-ratio " + cv::format("%g", p.minMarkerLengthRatioOriginalImg) +
           " (OpenCV's ARUco3 would search a " + std::to_string(seg_w) + "x" + std::to_string(seg_h) +
           " image): lower min-marker-length-ratio";
  return "";
}

ArucoDetector::ArucoDetector(cv::Ptr<cv::aruco::Dictionary> dict,
                             const cv::aruco::DetectorParameters &params)
    : opencv_(dict, params), decoder_(dict, DecodeParams{}) {}

void ArucoDetector::detect(const cv::Mat &gray, Markers &out) {
  out.clear();
  rejected_quads_.clear();
  if (too_small(gray.cols, gray.rows)) return;
  ids_.clear();
  opencv_.detect(gray, corners_, ids_, rejected_);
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
  // OpenCV's rejected candidates, less those inside a decoded marker (its cells' contours).
  rejected_quads_.reserve(rejected_.size());
  for (const auto &r : rejected_) {
    if (r.size() != 4) continue;
    const cv::Point2f c = (r[0] + r[1] + r[2] + r[3]) * 0.25f;
    bool on_marker = false;
    for (const Marker &m : out) {
      bool in = true;
      for (int k = 0; k < 4 && in; ++k) {
        const cv::Point2f a = m.corners[k], b = m.corners[(k + 1) % 4];
        in = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x) >= 0.f;
      }
      on_marker = on_marker || in;
    }
    if (!on_marker) rejected_quads_.push_back({r[0], r[1], r[2], r[3]});
  }
}

}  // namespace uwar::detect
