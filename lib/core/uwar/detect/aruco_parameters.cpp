#include "uwar/detect/aruco_parameters.hpp"

#include <cmath>
#include <type_traits>

#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/io/storage_file.hpp"

namespace uwar::detect {

const std::vector<ArucoParameter> &aruco_parameters() {
  using P = cv::aruco::DetectorParameters;
  // Never destroyed (see dictionary.cpp): a streaming thread may read it while the process exits.
  // OpenCV asserts that the perimeter rates and the polygon accuracy are above 0 (on the
  // first frame): their ranges start at 1e-3.
  static const auto &t = *new std::vector<ArucoParameter>{
      {"adaptiveThreshWinSizeMin", "adaptive-thresh-win-size-min", "Smallest adaptive-threshold window (pixels)",
       &P::adaptiveThreshWinSizeMin, 3, 1001},
      {"adaptiveThreshWinSizeMax", "adaptive-thresh-win-size-max", "Largest adaptive-threshold window (pixels)",
       &P::adaptiveThreshWinSizeMax, 3, 1001},
      {"adaptiveThreshWinSizeStep", "adaptive-thresh-win-size-step", "Step between adaptive-threshold windows (pixels)",
       &P::adaptiveThreshWinSizeStep, 1, 1001},
      {"adaptiveThreshConstant", "adaptive-thresh-constant", "Constant subtracted from the local mean when thresholding",
       &P::adaptiveThreshConstant, -255, 255},
      {"minMarkerPerimeterRate", "min-marker-perimeter-rate", "Smallest marker perimeter, relative to the longer image side",
       &P::minMarkerPerimeterRate, 1e-3, 16},
      {"maxMarkerPerimeterRate", "max-marker-perimeter-rate", "Largest marker perimeter, relative to the longer image side",
       &P::maxMarkerPerimeterRate, 1e-3, 16},
      {"polygonalApproxAccuracyRate", "polygonal-approx-accuracy-rate", "Polygon approximation accuracy, relative to the perimeter",
       &P::polygonalApproxAccuracyRate, 1e-3, 1},
      {"minCornerDistanceRate", "min-corner-distance-rate", "Smallest corner distance, relative to the perimeter",
       &P::minCornerDistanceRate, 0, 1},
      {"minDistanceToBorder", "min-distance-to-border", "Smallest distance of a corner to the image border (pixels)",
       &P::minDistanceToBorder, 0, 10000},
      {"minMarkerDistanceRate", "min-marker-distance-rate",
       "Smallest distance between two markers' corners, relative to the perimeter", &P::minMarkerDistanceRate, 0, 1},
      {"cornerRefinementMethod", nullptr, "Corner refinement: 0 none, 1 subpix, 2 contour, 3 apriltag",
       &P::cornerRefinementMethod, 0, 3},
      {"cornerRefinementWinSize", "corner-refinement-win-size", "Window of the corner refinement (pixels)",
       &P::cornerRefinementWinSize, 1, 100},
      {"cornerRefinementMaxIterations", "corner-refinement-max-iterations", "Iterations of the corner refinement",
       &P::cornerRefinementMaxIterations, 1, 1000},
      {"cornerRefinementMinAccuracy", "corner-refinement-min-accuracy", "Accuracy at which the corner refinement stops",
       &P::cornerRefinementMinAccuracy, 0, 10},
      {"markerBorderBits", "marker-border-bits", "Width of the marker border in bits", &P::markerBorderBits, 1, 8},
      {"perspectiveRemovePixelPerCell", "perspective-remove-pixel-per-cell", "Pixels per cell when reading the bits",
       &P::perspectiveRemovePixelPerCell, 1, 64},
      {"perspectiveRemoveIgnoredMarginPerCell", "perspective-remove-ignored-margin-per-cell",
       "Margin of each cell ignored when reading its bit", &P::perspectiveRemoveIgnoredMarginPerCell, 0, 0.5},
      {"maxErroneousBitsInBorderRate", "max-erroneous-bits-in-border-rate", "Largest fraction of wrong border bits",
       &P::maxErroneousBitsInBorderRate, 0, 1},
      {"minOtsuStdDev", "min-otsu-std-dev", "Smallest grey standard deviation of a candidate", &P::minOtsuStdDev, 0, 255},
      {"errorCorrectionRate", "error-correction-rate",
       "Fraction of the dictionary's correctable bits that are corrected", &P::errorCorrectionRate, 0, 1},
      {"aprilTagQuadDecimate", nullptr, "AprilTag corner refinement: decimation", &P::aprilTagQuadDecimate, 0, 16},
      {"aprilTagQuadSigma", nullptr, "AprilTag corner refinement: blur sigma", &P::aprilTagQuadSigma, 0, 16},
      {"aprilTagMinClusterPixels", nullptr, "AprilTag corner refinement: smallest cluster", &P::aprilTagMinClusterPixels, 0, 1e6},
      {"aprilTagMaxNmaxima", nullptr, "AprilTag corner refinement: corner candidates", &P::aprilTagMaxNmaxima, 1, 1000},
      {"aprilTagCriticalRad", nullptr, "AprilTag corner refinement: critical angle (rad)", &P::aprilTagCriticalRad, 0, 3.15},
      {"aprilTagMaxLineFitMse", nullptr, "AprilTag corner refinement: line fit error", &P::aprilTagMaxLineFitMse, 0, 1e4},
      {"aprilTagMinWhiteBlackDiff", nullptr, "AprilTag corner refinement: contrast", &P::aprilTagMinWhiteBlackDiff, 0, 255},
      {"aprilTagDeglitch", nullptr, "AprilTag corner refinement: deglitch", &P::aprilTagDeglitch, 0, 1},
      {"detectInvertedMarker", "detect-inverted-marker", "Also detect markers printed white on black",
       &P::detectInvertedMarker, 0, 1},
      {"useAruco3Detection", nullptr, "ARUco3's faster detection", &P::useAruco3Detection, 0, 1},
      {"minSideLengthCanonicalImg", nullptr, "ARUco3: side of the canonical marker image (pixels)",
       &P::minSideLengthCanonicalImg, 1, 1000},
      {"minMarkerLengthRatioOriginalImg", nullptr, "ARUco3: smallest marker side, relative to the image",
       &P::minMarkerLengthRatioOriginalImg, 0, 1},
  };
  return t;
}

std::vector<std::string> load_detector_parameters(const std::string &path, cv::aruco::DetectorParameters &params) {
  const io::StorageNode root = io::read_storage_file(path, "parameters file");
  auto fail = [&](int line, const std::string &why) {
    throw Error("parameters file '" + path + "': line " + std::to_string(line) + ": " + why);
  };
  if (!root.is_map()) fail(root.line, "expected 'name: value' parameters at the top level");
  cv::aruco::DetectorParameters p = params;
  std::vector<std::string> ignored;
  int read = 0;
  for (const auto &field_of_file : root.fields) {
    const std::string &key = field_of_file.first;  // (not a structured binding: lambdas capture it below)
    const io::StorageNode &value = field_of_file.second;
    const ArucoParameter *spec = nullptr;
    for (const ArucoParameter &a : aruco_parameters())
      if (key == a.key) spec = &a;
    if (!spec) {
      ignored.push_back(key);
      continue;
    }
    std::visit([&](auto field) {
      using T = std::remove_reference_t<decltype(p.*field)>;
      const std::string range = std::is_same_v<T, bool> ? "0 or 1 (false or true)"
                                                        : "in " + cv::format("%g", spec->min) + ".." + cv::format("%g", spec->max);
      double v = 0;
      const bool is_bool_word = value.is_scalar() && !value.quoted && (value.text == "true" || value.text == "false");
      if (std::is_same_v<T, bool> && is_bool_word) v = value.text == "true";
      else if (!value.number(&v))
        fail(value.line, key + ": '" + io::shown(value.text) + "' is not a number " + range + (value.quoted ? " (it is quoted: a text)" : ""));
      if (v < spec->min || v > spec->max || (!std::is_floating_point_v<T> && v != std::floor(v)))
        fail(value.line, key + ": " + io::shown(value.text) + " is not " + (std::is_floating_point_v<T> ? "" : "an integer ") + range);
      p.*field = (T) v;
    }, spec->field);
    ++read;
  }
  if (!read) fail(root.line, "holds no detector parameters (keys like adaptiveThreshWinSizeMin)");
  params = p;
  return ignored;
}

}  // namespace uwar::detect
