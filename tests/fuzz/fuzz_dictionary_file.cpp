// OpenCV custom dictionary files: either a dictionary or uwar::Error, nothing else.
#include "fuzz_util.h"
#include "uwar/detect/dictionary.hpp"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  cv::redirectError([](int, const char *, const char *, const char *, int, void *) { return 0; });
  const std::string path = uwfuzz::as_file(data, size, ".yml");
  try {
    auto dict = uwar::detect::load_aruco_dictionary(path);
    if (dict->bytesList.rows <= 0) __builtin_trap();  // a dictionary must hold markers
  } catch (const uwar::Error &) {
  }
  return 0;
}
