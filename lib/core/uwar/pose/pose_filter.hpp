// A temporal filter on a pose (SE(3)): the One-Euro filter (Casiez, Roussel, Vogel, CHI
// 2012) on the rotation, in the tangent space of the last filtered rotation, and on the
// translation. Its cutoff rises with the speed: heavy smoothing when the camera is still
// (the villa does not shake), little lag when it moves. Rotation speed is in rad/s,
// translation speed relative to the distance (1/s), so one beta serves both.
#pragma once

#include <opencv2/core.hpp>

namespace uwar::pose {

struct PoseFilterParams {
  double min_cutoff = 0.5;  // Hz, cutoff at rest
  double beta = 20.0;       // cutoff gain per unit of speed (Hz per rad/s)
  double d_cutoff = 4.0;    // Hz, cutoff of the speed estimate
  // The translation is blended from where its filtered speed carries it, fully from this
  // speed (relative to the distance, 1/s) on, by (speed / lead_speed)^2 below it (the speed
  // of a still view's noise is not extrapolated); 0: no lead, the plain One-Euro filter.
  double lead_speed = 0.2;
  // A change larger than this (rotation in rad, translation relative to the distance) is
  // a new situation, not noise: followed at once.
  double jump_rotation = 0.5, jump_translation = 0.2;
  // Frames without a pose after which the filter starts afresh.
  double max_gap_s = 0.5;
};

class PoseFilter {
 public:
  explicit PoseFilter(const PoseFilterParams &p = {}) : p_(p) {}
  void reset() { have_ = false; }
  // The pose measured at time t (seconds, increasing) in, the filtered pose out.
  void filter(double t, cv::Vec3d &rvec, cv::Vec3d &tvec);
  const PoseFilterParams &params() const { return p_; }

 private:
  PoseFilterParams p_;
  bool have_ = false;
  double t_ = 0;
  cv::Matx33d r_;             // filtered rotation
  cv::Vec3d tv_;              // filtered translation
  cv::Vec3d dr_, dt_;         // filtered speeds (rad/s; 1/s relative to the distance)
};

}  // namespace uwar::pose
