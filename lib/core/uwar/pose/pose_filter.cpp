#include "uwar/pose/pose_filter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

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

namespace uwar::pose {

namespace {

using Vec6 = cv::Vec<double, 6>;
using Mat12 = cv::Matx<double, 12, 12>;
using Mat6 = cv::Matx66d;

cv::Matx33d exp_so3(const cv::Vec3d &w) {
  cv::Matx33d r;
  cv::Rodrigues(w, r);
  return r;
}

cv::Vec3d log_so3(const cv::Matx33d &r) {
  cv::Vec3d w;
  cv::Rodrigues(r, w);
  return w;
}

// The measurement's covariance: the information inverted with the weakest prior added
// (directions the corners do not pin get that prior's variance, not infinity).
Mat6 covariance_of(const Mat6 &information, const PoseKalmanParams &p) {
  Mat6 a = information;
  for (int k = 0; k < 3; ++k) a(k, k) += 1.0 / (p.max_sigma_rotation * p.max_sigma_rotation);
  for (int k = 3; k < 6; ++k) a(k, k) += 1.0 / (p.max_sigma_translation * p.max_sigma_translation);
  bool ok = false;
  Mat6 c = a.inv(cv::DECOMP_CHOLESKY, &ok);  // (on failure Matx::inv returns zeros, not NaN)
  if (!ok || !std::isfinite(c(0, 0))) c = a.inv(cv::DECOMP_SVD);
  return 0.5 * (c + c.t());
}

}  // namespace

void PoseKalman::start(const cv::Matx33d &r, const cv::Vec3d &tvec, const Mat6 &cov) {
  r_ = r;
  tv_ = tvec;
  v_ = Vec6::all(0);
  P_ = Mat12::zeros();
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) P_(i, j) = cov(i, j);
  // Speeds unknown at a start: a diver's turn (1 rad/s) and approach (0.5 of the distance/s).
  for (int k = 6; k < 9; ++k) P_(k, k) = 1.0;
  for (int k = 9; k < 12; ++k) P_(k, k) = 0.25;
  // The process noise starts at its largest (follows), the innovations lower it.
  q_rot_ = p_.rotation_noise;
  nis_ = 6;
  have_ = true;
}

void PoseKalman::filter(double t, cv::Vec3d &rvec, cv::Vec3d &tvec, const Mat6 &information) {
  const cv::Matx33d r = exp_so3(rvec);
  const Mat6 cov = covariance_of(information, p_);
  const double dt = t - t_;
  const double dist = std::max(1e-6, cv::norm(tvec));
  if (!have_ || !(dt > 0) || dt > p_.max_gap_s) {
    start(r, tvec, cov);
    t_ = t;
    return;
  }
  t_ = t;
  // Predict: constant speed, white-noise acceleration.
  const cv::Vec3d w_speed(v_[0], v_[1], v_[2]), t_speed(v_[3], v_[4], v_[5]);
  const cv::Matx33d rp = r_ * exp_so3(w_speed * dt);
  const cv::Vec3d tp = tv_ + t_speed * (dist * dt);
  Mat12 F = Mat12::eye();
  for (int k = 0; k < 6; ++k) F(k, k + 6) = dt;
  const bool adaptive = p_.rotation_noise_min < p_.rotation_noise;
  if (!adaptive) q_rot_ = p_.rotation_noise;
  Mat12 Q = Mat12::zeros();
  for (int k = 0; k < 6; ++k) {
    const double q = k < 3 ? q_rot_ : p_.translation_noise;
    Q(k, k) = q * dt * dt * dt / 3;
    Q(k, k + 6) = Q(k + 6, k) = q * dt * dt / 2;
    Q(k + 6, k + 6) = q * dt;
  }
  P_ = F * P_ * F.t() + Q;
  // The innovation, in the predicted pose's tangent space.
  const cv::Vec3d w = log_so3(rp.t() * r);
  const cv::Vec3d dx = (tvec - tp) * (1.0 / dist);
  if (cv::norm(w) > p_.jump_rotation || cv::norm(dx) > p_.jump_translation) {
    start(r, tvec, cov);  // a new situation (e.g. the other solution of the ambiguity)
    return;
  }
  const Vec6 y(w[0], w[1], w[2], dx[0], dx[1], dx[2]);
  Mat6 S;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) S(i, j) = P_(i, j) + cov(i, j);
  bool ok = false;
  Mat6 Si = S.inv(cv::DECOMP_CHOLESKY, &ok);
  double d2 = y.dot(Si * y);
  if (!ok || !std::isfinite(d2)) {  // no inverse (zeros, not NaN): start again from this measurement
    start(r, tvec, cov);
    return;
  }
  if (adaptive) {
    nis_ += p_.adapt_rate * (std::min(d2, p_.gate) - nis_);
    q_rot_ = std::clamp(q_rot_ * std::clamp(nis_ / 6.0, 0.5, 4.0), p_.rotation_noise_min, p_.rotation_noise);
  }
  if (d2 > p_.gate) {
    // More change than the model expects: a real motion. The prediction's covariance is
    // widened until the innovation is at the gate (fading memory), so the filter follows
    // it at once in the directions the corners pin and keeps smoothing the others.
    for (int it = 0; it < 3 && d2 > p_.gate; ++it) {
      P_ *= d2 / p_.gate;
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) S(i, j) = P_(i, j) + cov(i, j);
      Si = S.inv(cv::DECOMP_CHOLESKY);
      d2 = y.dot(Si * y);
    }
  }
  cv::Matx<double, 12, 6> PHt;
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 6; ++j) PHt(i, j) = P_(i, j);
  const cv::Matx<double, 12, 6> K = PHt * Si;
  const cv::Vec<double, 12> x = K * y;
  P_ = P_ - K * PHt.t();
  P_ = 0.5 * (P_ + P_.t());
  r_ = rp * exp_so3(cv::Vec3d(x[0], x[1], x[2]));
  tv_ = tp + cv::Vec3d(x[3], x[4], x[5]) * dist;
  for (int k = 0; k < 6; ++k) v_[k] += x[k + 6];
  rvec = log_so3(r_);
  tvec = tv_;
}

Mat6 pose_information(const std::vector<cv::Point3f> &obj, const std::vector<cv::Point2f> &img,
                      const cv::Vec3d &rvec, const cv::Vec3d &tvec, const cv::Matx33d &camera_matrix,
                      const cv::Mat &distortion, double sigma0_px) {
  const size_t n = obj.size();
  if (n == 0) return Mat6::zeros();
  // Scratch kept per thread (one estimator per element's streaming thread): no allocation
  // per frame once the largest board was seen.
  thread_local std::vector<cv::Point3d> obj3;
  thread_local std::vector<cv::Point2d> base, moved[6];
  obj3.assign(obj.begin(), obj.end());
  cv::projectPoints(obj3, rvec, tvec, camera_matrix, distortion, base);
  double ssr = 0;
  for (size_t i = 0; i < n; ++i) {
    const cv::Point2d d = base[i] - cv::Point2d(img[i]);
    ssr += d.x * d.x + d.y * d.y;
  }
  const double sigma2 = (ssr + 4 * sigma0_px * sigma0_px) / std::max(1.0, 2.0 * n - 6 + 4);
  const cv::Matx33d r = exp_so3(rvec);
  const double dist = std::max(1e-6, cv::norm(tvec));
  const double eps = 1e-6;
  for (int k = 0; k < 6; ++k) {
    cv::Vec3d rv = rvec, tv = tvec;
    if (k < 3) {
      cv::Vec3d d(0, 0, 0);
      d[k] = eps;
      rv = log_so3(r * exp_so3(d));
    } else {
      tv[k - 3] += eps * dist;
    }
    cv::projectPoints(obj3, rv, tv, camera_matrix, distortion, moved[k]);
  }
  Mat6 info = Mat6::zeros();
  for (size_t i = 0; i < n; ++i) {
    Vec6 jx, jy;
    for (int k = 0; k < 6; ++k) {
      jx[k] = (moved[k][i].x - base[i].x) / eps;
      jy[k] = (moved[k][i].y - base[i].y) / eps;
    }
    info += jx * jx.t() + jy * jy.t();
  }
  return info * (1.0 / sigma2);
}

double PoseKalman::rotation_sigma() const {
  if (!have_) return 0;
  cv::Matx33d rr;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rr(i, j) = 0.5 * (P_(i, j) + P_(j, i));
  cv::Vec3d ev;
  cv::eigen(rr, ev);
  return std::sqrt(std::max(0.0, ev[0]));
}

double rotation_sigma(const Mat6 &information) {
  // The rotation's marginal information is the Schur complement of the translation block,
  // I_rr - I_rt I_tt^-1 I_tr; its smallest eigenvalue is the worst-pinned direction's 1/sigma^2.
  // A direction nothing pins (singular or not finite) has an infinite sigma, so the guard
  // refuses it (a pseudo-inverse would give it 0).
  cv::Matx33d rr, rt, tt;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      rr(i, j) = information(i, j);
      rt(i, j) = information(i, 3 + j);
      tt(i, j) = information(3 + i, 3 + j);
    }
  bool ok = true;
  for (int i = 0; i < 3 && ok; ++i)
    for (int j = 0; j < 6 && ok; ++j) ok = std::isfinite(information(i, j)) && std::isfinite(information(3 + i, j));
  if (!ok) return std::numeric_limits<double>::infinity();
  cv::Matx33d tt_inv;
  if (cv::invert(tt, tt_inv, cv::DECOMP_CHOLESKY) == 0) return std::numeric_limits<double>::infinity();
  const cv::Matx33d schur = rr - rt * tt_inv * rt.t();
  cv::Vec3d ev;
  cv::eigen(0.5 * (schur + schur.t()), ev);  // descending
  const double lo = ev[2];
  if (!(lo > 0) || !std::isfinite(lo)) return std::numeric_limits<double>::infinity();
  return 1.0 / std::sqrt(lo);
}

}  // namespace uwar::pose
