// Every detector of uwar-core on images of random size, stride and content: markers or
// nothing, never a crash. The first bytes choose the size, padding and detector.
// Invariants: corners finite and near the image, ids within the dictionary, the image
// (a read-only view) and its row padding untouched.
#include <cstring>
#include <memory>
#include <vector>

#include "fuzz_util.h"
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/uwaruco_detector.hpp"

namespace {

struct Entry {
  std::unique_ptr<uwar::detect::MarkerDetector> detector;
  int max_id;      // ids are 0 .. max_id
  bool uwaruco;    // stateful: reset and run twice (second run masked by the first's markers)
};

std::vector<Entry> &detectors() {
  static std::vector<Entry> d = [] {
    std::vector<Entry> v;
    auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
    const int n = dict->bytesList.rows - 1;
    v.push_back({std::make_unique<uwar::detect::ArucoDetector>(dict, cv::aruco::DetectorParameters()), n, false});
    v.push_back({std::make_unique<uwar::detect::ArucoDetector>(dict, uwar::detect::aruco3_parameters()), n, false});
    uwar::detect::UwArucoParams uw;
    v.push_back({std::make_unique<uwar::detect::UwArucoDetector>(dict, uw), n, true});
    // Shrunk contour search and a fixed mask: the other code paths of UWARUco.
    uw.max_search_side = 48;
    uw.feedback = false;
    uw.fixed_brightness_threshold = 40;
    uw.fixed_noise_threshold = 20;
    v.push_back({std::make_unique<uwar::detect::UwArucoDetector>(dict, uw), n, true});
    uwar::detect::AprilTagParams at;
    v.push_back({std::make_unique<uwar::detect::AprilTagDetector>(uwar::detect::AprilTagFamily::native("tag36h11"), at), 586, false});
    at.quad_decimate = 1.0f;
    at.quad_sigma = 0.8f;
    v.push_back({std::make_unique<uwar::detect::AprilTagDetector>(
                     uwar::detect::AprilTagFamily::from_aruco(*dict, "DICT_6X6_50"), at), n, false});
    return v;
  }();
  return d;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (size < 4) return 0;
  const int w = 1 + data[0] % 160, h = 1 + data[1] % 120, pad = data[2] % 8;
  auto &all = detectors();
  Entry &e = all[data[3] % all.size()];
  data += 4;
  size -= 4;
  const size_t stride = w + pad;
  std::vector<uint8_t> pixels(stride * h, 0xA5);  // padding keeps 0xA5
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w && size; ++x) pixels[y * stride + x] = data[(y * w + x) % size];
  const std::vector<uint8_t> before = pixels;
  cv::Mat gray(h, w, CV_8UC1, pixels.data(), stride);  // a padded view, as from GStreamer
  uwar::Markers out;
  if (e.uwaruco) static_cast<uwar::detect::UwArucoDetector &>(*e.detector).reset();
  for (int run = 0; run < (e.uwaruco ? 2 : 1); ++run) {
    e.detector->detect(gray, out);
    for (const auto &m : out) {
      uwfuzz::require(m.id >= 0 && m.id <= e.max_id, "id within the dictionary");
      for (const auto &c : m.corners)
        uwfuzz::require(uwfuzz::finite(c) && c.x > -w && c.x < 2 * w && c.y > -h && c.y < 2 * h,
                        "corners finite and near the image");
    }
  }
  uwfuzz::require(std::memcmp(before.data(), pixels.data(), pixels.size()) == 0,
                  "the detector left the image and its padding alone");
  return 0;
}
