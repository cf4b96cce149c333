// cv::parallel_for_ over a lambda without its per-call heap allocation: OpenCV's lambda
// overload copies the functor into a std::function, which allocates once the captures
// exceed its small buffer (every [&] lambda with three or more references). The body here
// lives on the caller's stack and only refers to the lambda.
#pragma once

#include <opencv2/core/utility.hpp>

namespace uwar::imgproc {

template <typename F>
void parallel_rows(const cv::Range &range, const F &f, double nstripes = -1.) {
  struct Body final : cv::ParallelLoopBody {
    const F &f;
    explicit Body(const F &fn) : f(fn) {}
    void operator()(const cv::Range &r) const override { f(r); }
  };
  cv::parallel_for_(range, Body(f), nstripes);
}

}  // namespace uwar::imgproc
