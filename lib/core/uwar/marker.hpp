// The marker vocabulary every domain of uwar-core shares: detectors report Markers, the tracker
// and board recovery refine them, pose estimation, scoring, the scene renderer's ground truth
// and the elements' metadata read them.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar {

// Four image points in ArUco order: top-left, top-right, bottom-right, bottom-left.
using Quad = std::array<cv::Point2f, 4>;

// How a marker came to be reported (bits of Marker::flags; UwMarker's flags mirror them).
enum MarkerFlag : unsigned {
  kMarkerTracked = 1u << 0,    // not detected in this frame: carried over from earlier frames
  kMarkerRecovered = 1u << 1,  // decoded by a second look (board-aware recovery, a retry on a
                               // predicted or rejected quad), not by the detector's first pass
};

// One detected square marker. Corners are in ArUco order: top-left, top-right,
// bottom-right, bottom-left of the marker as printed, in image pixels.
struct Marker {
  int id = -1;
  Quad corners{};
  int hamming = 0;          // bits corrected when decoding
  float confidence = 0.f;   // decision margin in grey levels (AprilTag's definition)
  unsigned flags = 0;       // MarkerFlag bits
};

using Markers = std::vector<Marker>;

}  // namespace uwar
