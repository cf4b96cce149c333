// Internal to the bilateral filter (bilateral.cpp, bilateral_avx2.cpp, bilateral_avx512.cpp):
// one output row.
#pragma once

#include <cstdint>

namespace uwar::imgproc::bilateral_detail {

struct Row {
  const uint8_t *const *neighbour;  // per window offset k: the neighbour of column 0
  const uint8_t *centre;            // the source row itself
  const float *space_weight, *color_weight;
  int taps, width;
  uint8_t *out;
};

// OpenCV's baseline order (SSE2, 4 lanes, separate multiply and add) and its AVX2 order (8
// lanes, fused multiply-add). The AVX2 one is compiled with -mavx2 -mfma; call it only when
// cv::checkHardwareSupport says AVX2 and FMA3 (the test OpenCV's dispatch makes).
void filter_row_baseline(const Row &row);
void filter_row_avx2(const Row &row);
// The AVX2 order on 16 lanes, for CPUs that also have AVX-512 (F, CD, BW, DQ, VL).
void filter_row_avx512(const Row &row);
// Whether filter_row_avx2 / filter_row_avx512 were built (x86-64).
bool have_avx2_kernel();
bool have_avx512_kernel();

}  // namespace uwar::imgproc::bilateral_detail
