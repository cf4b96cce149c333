// Camera intrinsics for pose estimation: OpenCV FileStorage or ROS camera_info files,
// plain values, or an approximate field of view; scaled to the stream's resolution.
#pragma once

#include <array>
#include <string>

#include <opencv2/core.hpp>

#include "uwar/marker.hpp"

namespace uwar::pose {

struct Calibration {
  cv::Matx33d camera_matrix = cv::Matx33d::eye();
  std::array<double, 5> distortion{};  // k1 k2 p1 p2 k3
  int width = 0, height = 0;           // resolution it was made for; 0 = unknown

  double fx() const { return camera_matrix(0, 0); }
  double fy() const { return camera_matrix(1, 1); }
  double cx() const { return camera_matrix(0, 2); }
  double cy() const { return camera_matrix(1, 2); }
  cv::Mat distortion_mat() const { return cv::Mat(1, 5, CV_64F, const_cast<double *>(distortion.data())); }

  // The same camera for frames of width x height (pixel-centre convention). Unchanged
  // when the resolution is unknown or equal.
  Calibration scaled_to(int new_width, int new_height) const;
};

// Reads a file as OpenCV writes it (YAML/XML/JSON with camera_matrix and
// distortion_coefficients as opencv-matrix, optional image_width/image_height) or a ROS
// camera_info YAML (camera_matrix: {rows, cols, data: [...]}, distortion_coefficients,
// image_width, image_height), with uwar's reader (uwar/io/storage_file.hpp). Throws uwar::Error
// naming the file, the line and the key for a missing/malformed file, key or a non-positive
// focal length.
Calibration load_calibration(const std::string &path);

// From values; distortion "k1,k2,p1,p2,k3" (fewer values allowed, the rest 0; "" = none).
Calibration calibration_from_values(double fx, double fy, double cx, double cy,
                                    const std::string &distortion);
// Parses "k1,k2,p1,p2,k3" (up to 5 numbers); throws uwar::Error naming the bad entry.
std::array<double, 5> parse_distortion(const std::string &text);
// A pinhole camera with a horizontal field of view of fov_deg and the centre in the middle.
Calibration calibration_from_fov(double fov_deg, int width, int height);

}  // namespace uwar::pose
