// A temporal filter on a pose (SE(3)): the One-Euro filter (Casiez, Roussel, Vogel, CHI
// 2012) on the rotation, in the tangent space of the last filtered rotation, and on the
// translation. Its cutoff rises with the speed: heavy smoothing when the camera is still
// (the villa does not shake), little lag when it moves. Rotation speed is in rad/s,
// translation speed relative to the distance (1/s), so one beta serves both.
#pragma once

#include <vector>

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

// A Kalman filter on the pose (SE(3), constant velocity) whose measurement covariance is the
// pose's own: the inverse of J^T J / sigma^2, J the Jacobian of the corners' reprojection with
// respect to the pose, sigma^2 from the reprojection residuals (pose_information in
// pose_estimator.hpp). A small or far board pins its position across the line of sight and
// its rotation about the line of sight, not the rotation about its in-plane axes nor the
// distance (they trade against each other in a shallow valley the corners' noise moves):
// those directions are smoothed hard, the well-pinned ones follow the measurement at once.
// State: the rotation (right perturbation, rad), the translation relative to the distance,
// and both speeds; the motion is a white-noise acceleration. A measurement the prediction
// cannot explain (Mahalanobis distance beyond `gate`) is a real, unexpected motion: the
// prediction's covariance is widened until the innovation is at the gate (fading memory), so
// the pinned directions follow it at once; a change beyond jump_rotation / jump_translation
// starts the filter again from the measurement.
struct PoseKalmanParams {
  // Spectral density of the motion's acceleration: rotation rad^2/s^3, translation
  // (relative to the distance) 1/s^3. Larger: follows faster, smooths less.
  double rotation_noise = 10.0, translation_noise = 0.02;
  // Adaptive process noise (covariance matching): the rotation's spectral density follows the
  // innovations between rotation_noise_min and rotation_noise: each frame it is multiplied by
  // the running mean (adapt_rate per frame) of the squared Mahalanobis distance over its
  // expectation, 6, clamped to 0.5 .. 4 x: a still view's innovations (explained by the
  // corners' noise) lower it, a hand's shake (innovations beyond the model) raises it within
  // a few frames. rotation_noise_min >= rotation_noise: fixed at rotation_noise.
  double rotation_noise_min = 0.01;
  double adapt_rate = 0.3;
  // Squared Mahalanobis distance of the innovation (6 degrees of freedom) beyond which
  // the measurement is taken as it is.
  double gate = 100.0;
  // Weakest prior on a measurement direction the corners do not pin at all (rad; relative).
  double max_sigma_rotation = 1.0, max_sigma_translation = 1.0;
  double jump_rotation = 0.5, jump_translation = 0.2;  // as PoseFilterParams
  double max_gap_s = 0.5;
};

class PoseKalman {
 public:
  explicit PoseKalman(const PoseKalmanParams &p = {}) : p_(p) {}
  void reset() { have_ = false; }
  // The pose measured at time t (seconds, increasing) with its information matrix (inverse
  // covariance, 6x6: rotation right perturbation in rad, then translation relative to the
  // distance) in, the filtered pose out.
  void filter(double t, cv::Vec3d &rvec, cv::Vec3d &tvec, const cv::Matx66d &information);
  const PoseKalmanParams &params() const { return p_; }
  // Standard deviation (rad) of the worst-pinned direction of the filtered rotation.
  double rotation_sigma() const;

 private:
  void start(const cv::Matx33d &r, const cv::Vec3d &tvec, const cv::Matx66d &cov);
  PoseKalmanParams p_;
  bool have_ = false;
  double t_ = 0;
  cv::Matx33d r_;                 // filtered rotation
  cv::Vec3d tv_;                  // filtered translation (m)
  cv::Vec<double, 6> v_;          // speeds: rotation rad/s (board frame), translation 1/s of the distance
  cv::Matx<double, 12, 12> P_;    // covariance of (pose increment, speeds)
  double q_rot_ = 0;              // the rotation's spectral density now (adaptive)
  double nis_ = 6;                // running mean of the innovations' squared Mahalanobis distance
 public:
  double rotation_noise_now() const { return q_rot_; }
};

// Information matrix (inverse covariance) of a pose solved from obj -> img: J^T J / sigma^2,
// J the Jacobian of the projections with respect to a right perturbation of the rotation
// (rad) and a translation relative to the distance, sigma^2 the residuals' variance
// (sum of squares + 4 sigma0^2) / (2n - 6 + 4), so four corners of one marker do not claim
// an exact fit.
cv::Matx66d pose_information(const std::vector<cv::Point3f> &obj, const std::vector<cv::Point2f> &img,
                             const cv::Vec3d &rvec, const cv::Vec3d &tvec, const cv::Matx33d &camera_matrix,
                             const cv::Mat &distortion, double sigma0_px = 0.3);
// Standard deviation (rad) of the worst-pinned rotation direction of an information matrix.
double rotation_sigma(const cv::Matx66d &information);

}  // namespace uwar::pose
