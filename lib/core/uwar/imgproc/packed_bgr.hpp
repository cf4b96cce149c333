// Packed RGB frames (any byte order, 3 or 4 bytes a pixel) to and from OpenCV's 8-bit
// BGR, for algorithms written on BGR (uwfusion, uwbcp).
#pragma once

#include <opencv2/core.hpp>

#include "uwar/imgproc/gray.hpp"

namespace uwar::imgproc {

// True when the packed layout already is 3-byte BGR (no reordering needed).
inline bool is_bgr(const PackedLayout &l) { return l.pixel_stride == 3 && l.b == 0 && l.g == 1 && l.r == 2; }

// packed (CV_8UC3/CV_8UC4 view) -> bgr (CV_8UC3, reallocated only when the size changes).
void packed_to_bgr(const cv::Mat &packed, const PackedLayout &layout, cv::Mat &bgr);
// bgr -> packed, same size; a fourth (padding/alpha) byte is left as it is.
void bgr_to_packed(const cv::Mat &bgr, const PackedLayout &layout, cv::Mat &packed);

}  // namespace uwar::imgproc
