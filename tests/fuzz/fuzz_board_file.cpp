// Board files (FileStorage YAML/XML: one board's markers, or a list of boards): boards
// with finite, non-degenerate corners or uwar::Error, nothing else.
#include "fuzz_util.h"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/pose/board.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  uwfuzz::quiet_opencv();
  const std::string path = uwfuzz::as_file(data, size, ".yml");
  try {
    const std::vector<uwar::pose::Board> boards = uwar::pose::load_board_file(path);
    uwfuzz::require(!boards.empty(), "at least one board");
    for (const uwar::pose::Board &b : boards) {
      uwfuzz::require(!b.markers.empty(), "a board has markers");
      uwfuzz::require(!b.name.empty(), "a board has a name");
      bool planar = true;
      for (const auto &m : b.markers)
        for (const cv::Point3f &c : m.second) {
          uwfuzz::require(uwfuzz::finite(c), "board corners finite");
          planar = planar && c.z == 0.f;
        }
      uwfuzz::require(b.planar == planar, "planar flag matches the corners");
    }
  } catch (const uwar::Error &) {
  }
  return 0;
}
