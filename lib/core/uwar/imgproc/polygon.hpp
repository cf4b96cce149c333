// Douglas-Peucker simplification of closed contours, allocation-free once its scratch has
// grown: uwaruco simplifies every contour of every threshold pass, and cv::approxPolyDP
// allocates two buffers for each contour longer than 136 points.
#pragma once

#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// What cv::approxPolyDP(contour, out, eps, closed=true) gives, point for point (tested):
// the same start (three passes to the farthest point), splits and final removal of points
// on nearly straight runs. `stack` is scratch.
void approx_closed_polygon(const cv::Point *contour, int count, double eps, std::vector<cv::Point> &out,
                           std::vector<std::pair<int, int>> &stack);
inline void approx_closed_polygon(const std::vector<cv::Point> &contour, double eps, std::vector<cv::Point> &out,
                                  std::vector<std::pair<int, int>> &stack) {
  approx_closed_polygon(contour.data(), static_cast<int>(contour.size()), eps, out, stack);
}

}  // namespace uwar::imgproc
