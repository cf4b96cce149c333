// The one-line value parsers behind element properties: marker lengths ("0:0.19,7:0.15"),
// distortion ("k1,k2,p1,p2,k3") and the names of paths, targets, environments, boards,
// dictionaries and AprilTag families. The first byte picks the parser, the rest is the text.
#include <string>

#include "fuzz_util.h"
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/pose/board.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/scene/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  uwfuzz::quiet_opencv();
  if (size < 1) return 0;
  const int which = data[0] % 7;
  const std::string text(reinterpret_cast<const char *>(data + 1), size - 1);
  try {
    switch (which) {
      case 0: {
        for (const auto &kv : uwar::pose::parse_marker_lengths(text)) {
          uwfuzz::require(kv.first >= 0, "marker ids not negative");
          uwfuzz::require(uwfuzz::finite(kv.second) && kv.second > 0, "marker lengths positive");
        }
        break;
      }
      case 1: {
        for (double v : uwar::pose::parse_distortion(text)) uwfuzz::require(uwfuzz::finite(v), "distortion finite");
        const uwar::pose::Calibration c = uwar::pose::calibration_from_values(800, 800, 320, 240, text);
        for (double v : c.distortion) uwfuzz::require(uwfuzz::finite(v), "distortion finite");
        break;
      }
      case 2:
        uwar::scene::path_from_name(text);
        break;
      case 3: {
        uwar::scene::SceneParams p;
        p.target = text;
        uwar::scene::apply_target_preset(p);
        uwar::scene::apply_environment(text, p);
        break;
      }
      case 4: {
        const uwar::pose::Board b = uwar::pose::preset_board(text);
        uwfuzz::require(!b.markers.empty(), "preset boards have markers");
        break;
      }
      case 5: {
        const bool known = uwar::detect::is_aruco_dictionary_name(text);
        auto dict = uwar::detect::aruco_dictionary(text);
        uwfuzz::require(known && dict && dict->bytesList.rows > 0, "a dictionary only for a known name");
        break;
      }
      case 6: {
        // Native families only: building a family from an ArUco dictionary is slow.
        if (!uwar::detect::AprilTagFamily::is_native_name(text)) break;
        auto f = uwar::detect::AprilTagFamily::native(text);
        uwfuzz::require(f && f->get(), "a native family");
        break;
      }
    }
  } catch (const uwar::Error &) {
  }
  return 0;
}
