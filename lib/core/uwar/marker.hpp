// Plain marker results shared by every detector of uwar-core.
#pragma once

#include <array>
#include <stdexcept>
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

// Every detector implements this: the grey image is a view (any stride), never written.
class MarkerDetector {
 public:
  virtual ~MarkerDetector() = default;
  virtual void detect(const cv::Mat &gray, Markers &out) = 0;
  // The candidate quads of the last detect() that looked like markers but were not decoded,
  // in image pixels (empty when the detector does not report them). Valid until the next
  // detect().
  virtual const std::vector<Quad> &rejected() const {
    static const std::vector<Quad> none;
    return none;
  }
  // Forgets frame-to-frame state (flush, new stream, restart).
  virtual void reset() {}
};

// Raised by uwar-core for bad user input (names, files, values); what() names the problem.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace uwar
