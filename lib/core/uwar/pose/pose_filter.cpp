#include "uwar/pose/pose_filter.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

namespace uwar::pose {

namespace {

// Smoothing factor of a first-order low-pass of cutoff fc (Hz) sampled every dt seconds.
double alpha(double fc, double dt) {
  const double tau = 1.0 / (2 * CV_PI * fc);
  return 1.0 / (1.0 + tau / dt);
}

}  // namespace

void PoseFilter::filter(double t, cv::Vec3d &rvec, cv::Vec3d &tvec) {
  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  const double dt = t - t_;
  const double dist = std::max(1e-6, cv::norm(tvec));
  if (have_ && dt > 0 && dt <= p_.max_gap_s) {
    // The measurement as seen from the filtered pose: rotation increment (tangent space)
    // and translation increment relative to the distance.
    cv::Vec3d w;
    cv::Rodrigues(r_.t() * r, w);
    const cv::Vec3d dx = (tvec - tv_) * (1.0 / dist);
    if (cv::norm(w) <= p_.jump_rotation && cv::norm(dx) <= p_.jump_translation) {
      const double ad = alpha(p_.d_cutoff, dt);
      dr_ = dr_ + ad * (w * (1.0 / dt) - dr_);
      dt_ = dt_ + ad * (dx * (1.0 / dt) - dt_);
      const double ar = alpha(p_.min_cutoff + p_.beta * cv::norm(dr_), dt);
      const double at = alpha(p_.min_cutoff + p_.beta * cv::norm(dt_), dt);
      cv::Matx33d step;
      cv::Rodrigues(cv::Vec3d(w * ar), step);
      r_ = r_ * step;
      // The translation blended from where its filtered speed carries it (an approach is
      // followed without falling behind; on a still view the speed is about zero). Not the
      // rotation: a small board's rotation noise is fast, and extrapolating it doubled the
      // jitter (env1 0.05 -> 0.09 degrees).
      const double v = cv::norm(dt_);
      const double lead = p_.lead_speed > 0 ? std::min(1.0, (v / p_.lead_speed) * (v / p_.lead_speed)) : 0.0;
      const cv::Vec3d ahead = tv_ + dt_ * (lead * dist * dt);
      tv_ = ahead + at * (tvec - ahead);
      t_ = t;
      cv::Rodrigues(r_, rvec);
      tvec = tv_;
      return;
    }
  }
  // Start (or start again): the measurement as it is.
  have_ = true;
  t_ = t;
  r_ = r;
  tv_ = tvec;
  dr_ = dt_ = cv::Vec3d(0, 0, 0);
}

}  // namespace uwar::pose
