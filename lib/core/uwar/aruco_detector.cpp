#include "uwar/aruco_detector.hpp"

namespace uwar {

cv::aruco::DetectorParameters aruco3_parameters(float min_marker_length_ratio,
                                                int min_side_length_canonical) {
  cv::aruco::DetectorParameters p;
  p.useAruco3Detection = true;
  p.minMarkerLengthRatioOriginalImg = min_marker_length_ratio;
  p.minSideLengthCanonicalImg = min_side_length_canonical;
  return p;
}

ArucoDetector::ArucoDetector(cv::Ptr<cv::aruco::Dictionary> dict,
                             const cv::aruco::DetectorParameters &params)
    : dict_(dict), settings_(params), working_(cv::aruco::DetectorParameters::create()),
      decoder_(dict, DecodeParams{}) {}

void ArucoDetector::detect(const cv::Mat &gray, Markers &out) {
  out.clear();
  rejected_quads_.clear();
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

}  // namespace uwar
