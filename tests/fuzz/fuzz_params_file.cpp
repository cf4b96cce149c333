// OpenCV detector parameters files: parameters or uwar::Error, nothing else.
#include "fuzz_util.h"
#include "uwar/detect/aruco_parameters.hpp"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  cv::redirectError([](int, const char *, const char *, const char *, int, void *) { return 0; });
  const std::string path = uwfuzz::as_file(data, size, ".yml");
  cv::aruco::DetectorParameters p;
  try {
    uwar::detect::load_detector_parameters(path, p);
  } catch (const uwar::Error &) {
  }
  return 0;
}
