// Camera calibration files (OpenCV FileStorage YAML/XML and ROS camera_info YAML, told
// apart by their first line): a usable calibration or uwar::Error, nothing else.
#include "fuzz_util.h"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/pose/calibration.hpp"

namespace {

void check_usable(const uwar::pose::Calibration &c) {
  for (double v : c.camera_matrix.val) uwfuzz::require(uwfuzz::finite(v), "camera matrix finite");
  for (double v : c.distortion) uwfuzz::require(uwfuzz::finite(v), "distortion finite");
  uwfuzz::require(c.fx() > 0 && c.fy() > 0, "focal lengths positive");
  uwfuzz::require(c.width >= 0 && c.height >= 0, "resolution not negative");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  uwfuzz::quiet_opencv();
  const std::string path = uwfuzz::as_file(data, size, ".yaml");
  try {
    const uwar::pose::Calibration c = uwar::pose::load_calibration(path);
    check_usable(c);
    // What uwpose does with it: scale to the stream's resolution.
    check_usable(c.scaled_to(640, 480));
    check_usable(c.scaled_to(1, 1));
  } catch (const uwar::Error &) {
  }
  return 0;
}
