// The interface every marker detector implements.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "uwar/marker.hpp"

namespace uwar::detect {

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

}  // namespace uwar::detect
