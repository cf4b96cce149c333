// Helpers for uwar's tests: the shared data folder, images, and running a real
// pipeline over an image and collecting the buffers that come out.
#pragma once

#include <string>
#include <vector>

#include <gst/gst.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace uwtest {

// ../shared/data next to the source tree (UWAR_DATA overrides); "" when absent.
std::string data_dir();

// Skips the calling test with a clear message when the shared data is absent.
#define UW_REQUIRE_DATA()                                                              \
  do {                                                                                 \
    if (uwtest::data_dir().empty())                                                    \
      GTEST_SKIP() << "../shared/data is absent: skipping the test on shared images"; \
  } while (0)

std::string data_path(const std::string &relative);
cv::Mat load_bgr(const std::string &relative);  // asserts it loads

// Output of a pipeline run: every buffer reaching the appsink (owned), the bus's
// element messages, and the first error (empty when none).
struct RunResult {
  std::vector<GstBuffer *> buffers;
  std::vector<GstStructure *> messages;
  std::string error;
  std::vector<std::string> warnings;  // GST_MESSAGE_WARNING texts
  RunResult() = default;
  RunResult(const RunResult &) = delete;
  RunResult &operator=(const RunResult &) = delete;
  RunResult(RunResult &&o) noexcept;
  ~RunResult();
};

// Runs "appsrc ! videoconvert ! video/x-raw,format=FORMAT ! <middle> ! appsink" with
// `repeat` copies of the BGR image. `middle` may be empty.
RunResult run_on_image(const cv::Mat &bgr, const std::string &format, const std::string &middle,
                       int repeat = 1);
// Runs a complete launch description that ends in "appsink name=sink" (optional).
RunResult run_launch(const std::string &description, const std::vector<cv::Mat> &frames = {},
                     const std::string &appsrc_caps = "");

struct Found {
  int id;
  std::string family;
  float corners[8];
};
// The markers of a buffer's newest detection meta (of `detector`, or any).
std::vector<Found> markers_of(GstBuffer *buffer, const char *detector = nullptr);

}  // namespace uwtest
