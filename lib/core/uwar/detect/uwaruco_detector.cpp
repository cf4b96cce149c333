#include "uwar/detect/uwaruco_detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include "uwar/error.hpp"
#include "uwar/imgproc/box_filter.hpp"
#include "uwar/imgproc/contours.hpp"
#include "uwar/imgproc/resize.hpp"

namespace uwar::detect {

namespace {

// Odd, 3 to 1001 (the windows' range: box sums stay far inside int), scaled from the 1080p value.
int scaled_window(int w, double scale) {
  int v = static_cast<int>(std::lround(std::min(w * scale, 1001.0)));
  if (v % 2 == 0) ++v;  // (at most 1001: odd)
  return std::max(3, v);
}

float cross(const cv::Point2f &o, const cv::Point2f &a, const cv::Point2f &b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

// Inside (or on) a convex quad with clockwise corners (image coordinates, y down).
bool inside_quad(const std::array<cv::Point2f, 4> &q, const cv::Point2f &p) {
  for (int i = 0; i < 4; ++i)
    if (cross(q[i], q[(i + 1) % 4], p) < 0.f) return false;
  return true;
}

cv::Point2f centroid(const std::array<cv::Point2f, 4> &q) {
  return (q[0] + q[1] + q[2] + q[3]) * 0.25f;
}

void check(bool ok, const std::string &what) {
  if (!ok) throw Error("uwaruco: " + what);
}

}  // namespace

UwArucoDetector::UwArucoDetector(cv::Ptr<cv::aruco::Dictionary> dict, const UwArucoParams &params)
    : dict_(std::move(dict)), params_(params) {
  check(!dict_.empty(), "no dictionary");
  check(params_.reference_side >= 16, "reference side " + std::to_string(params_.reference_side) +
                                          " is below 16 pixels");
  check(params_.max_search_side == 0 || params_.max_search_side >= 16,
        "max search side " + std::to_string(params_.max_search_side) +
            " is below 16 pixels (0: never shrink)");
  check(!params_.threshold_windows.empty(), "no threshold window given");
  for (int w : params_.threshold_windows)
    check(w >= 3 && w <= 1001, "threshold window " + std::to_string(w) + " is outside 3..1001");
  check(params_.block_size >= 2 && params_.block_size <= 256,
        "block size " + std::to_string(params_.block_size) + " is outside 2..256");
  check(params_.mask_radius >= 0 && params_.mask_radius <= 16,
        "mask radius " + std::to_string(params_.mask_radius) + " is outside 0..16");
  check(params_.brightness_factor >= 0 && params_.noise_factor >= 0,
        "negative feedback factor");
  check(params_.min_marker_perimeter_rate > 0 &&
            params_.min_marker_perimeter_rate < params_.max_marker_perimeter_rate,
        "min marker perimeter rate " + std::to_string(params_.min_marker_perimeter_rate) +
            " must be positive and below the max (" +
            std::to_string(params_.max_marker_perimeter_rate) + ")");
  check(params_.subpix_window_rate > 0, "subpix window rate must be positive");
  // (NaN passes GLib's range checks of double properties; here it would stall the polygon search.)
  check(params_.polygonal_approx_accuracy_rate >= 0 && params_.polygonal_approx_accuracy_rate <= 1,
        "polygonal approx accuracy rate must be in 0..1");
  check(params_.min_corner_distance_rate >= 0 && params_.min_corner_distance_rate <= 1,
        "min corner distance rate must be in 0..1");
  check(std::isfinite(params_.threshold_constant) && std::isfinite(params_.brightness_factor) &&
            std::isfinite(params_.noise_factor) && std::isfinite(params_.max_marker_perimeter_rate),
        "threshold constant, feedback factors and max marker perimeter rate must be finite");
  decoder_ = MarkerDecoder(dict_, params_.decode);
  cv::Mat ramp(1, 256, CV_8UC1);
  for (int v = 0; v < 256; ++v) ramp.data[v] = (uint8_t) v;
  cv::subtract(ramp, cv::Scalar(params_.threshold_constant), threshold_lut_);
  threshold_lut_.copyTo(frame_lut_);
  reset();
}

void UwArucoDetector::reset() {
  next_ = UwArucoFeedback{};
  if (!params_.feedback) {
    next_.brightness_threshold = params_.fixed_brightness_threshold;
    next_.noise_threshold = params_.fixed_noise_threshold;
    next_.masking = next_.brightness_threshold > 0 || next_.noise_threshold > 0;
  }
}

// Block minima and maxima, spread over mask_radius neighbouring blocks, turned into a
// full-resolution 0/255 mask. Rows are folded with vectorised cv::min/max first, so the
// scalar work is one pass over W x H / block values.
void UwArucoDetector::build_mask(const cv::Mat &gray, const UwArucoFeedback &fb, int block) {
  const int W = gray.cols, H = gray.rows;
  const int bw = (W + block - 1) / block, bh = (H + block - 1) / block;
  block_min_.create(bh, bw, CV_8UC1);
  block_max_.create(bh, bw, CV_8UC1);
  row_min_.create(1, W, CV_8UC1);
  row_max_.create(1, W, CV_8UC1);
  for (int by = 0; by < bh; ++by) {
    const int y0 = by * block, y1 = std::min(H, y0 + block);
    gray.row(y0).copyTo(row_min_);
    gray.row(y0).copyTo(row_max_);
    for (int y = y0 + 1; y < y1; ++y) {
      cv::min(row_min_, gray.row(y), row_min_);
      cv::max(row_max_, gray.row(y), row_max_);
    }
    const uint8_t *rmin = row_min_.ptr<uint8_t>(), *rmax = row_max_.ptr<uint8_t>();
    uint8_t *bmin = block_min_.ptr<uint8_t>(by), *bmax = block_max_.ptr<uint8_t>(by);
    for (int bx = 0; bx < bw; ++bx) {
      const int x0 = bx * block, x1 = std::min(W, x0 + block);
      uint8_t lo = 255, hi = 0;
      for (int x = x0; x < x1; ++x) {
        lo = std::min(lo, rmin[x]);
        hi = std::max(hi, rmax[x]);
      }
      bmin[bx] = lo;
      bmax[bx] = hi;
    }
  }
  if (params_.mask_radius > 0) {
    // Default 3x3 kernel applied mask_radius times: a (2r+1)^2 square of blocks.
    cv::erode(block_min_, block_min_e_, cv::Mat(), {-1, -1}, params_.mask_radius, cv::BORDER_REPLICATE);
    cv::dilate(block_max_, block_max_d_, cv::Mat(), {-1, -1}, params_.mask_radius, cv::BORDER_REPLICATE);
  } else {
    block_min_.copyTo(block_min_e_);
    block_max_.copyTo(block_max_d_);
  }
  block_mask_.create(bh, bw, CV_8UC1);
  for (int by = 0; by < bh; ++by) {
    const uint8_t *lo = block_min_e_.ptr<uint8_t>(by), *hi = block_max_d_.ptr<uint8_t>(by);
    uint8_t *m = block_mask_.ptr<uint8_t>(by);
    for (int bx = 0; bx < bw; ++bx)
      m[bx] = (hi[bx] >= fb.brightness_threshold && hi[bx] - lo[bx] >= fb.noise_threshold) ? 255 : 0;
  }
  mask_.create(H, W, CV_8UC1);
  for (int y = 0; y < H; ++y) {
    const uint8_t *m = block_mask_.ptr<uint8_t>(y / block);
    uint8_t *row = mask_.ptr<uint8_t>(y);
    for (int bx = 0; bx < bw; ++bx) {
      const int x0 = bx * block;
      std::memset(row + x0, m[bx], std::min(block, W - x0));
    }
  }
}

// Foreground = at most the window's mean minus the constant (ArUco's inverted
// ADAPTIVE_THRESH_MEAN_C, done with one box filter and vectorised compares).
void UwArucoDetector::threshold_pass(const cv::Mat &gray, int window, bool masked) {
  if (bordered_.rows != gray.rows + 2 || bordered_.cols != gray.cols + 2) {
    bordered_ = cv::Mat::zeros(gray.rows + 2, gray.cols + 2, CV_8UC1);
    binary_ = bordered_(cv::Rect(1, 1, gray.cols, gray.rows));
  }
  // cv::blur, cv::subtract(constant), cv::compare(CMP_LE) and the mask's AND in one pass,
  // with the same results: through a table made by cv::subtract itself, and for a whole
  // constant (the table is then a saturating subtraction) 16 pixels at a time.
  imgproc::box_mean(gray, window, mean_, colsum_);
#if CV_SIMD128
  const double c = params_.threshold_constant;
  const bool whole = c == std::floor(c) && std::fabs(c) <= 255;
  const int ci = static_cast<int>(c);
#endif
  const uint8_t *lut = frame_lut_.ptr<uint8_t>();
  for (int y = 0; y < gray.rows; ++y) {
    const uint8_t *g = gray.ptr<uint8_t>(y), *m = mean_.ptr<uint8_t>(y);
    const uint8_t *k = masked ? mask_.ptr<uint8_t>(y) : nullptr;
    uint8_t *b = binary_.ptr<uint8_t>(y);
    const int n = gray.cols;
    int x = 0;
#if CV_SIMD128
    if (whole) {  // saturating 8-bit subtraction (or addition of a negative constant), compare, AND
      const cv::v_uint8x16 vc = cv::v_setall_u8((uint8_t) std::abs(ci));
      const cv::v_uint8x16 all = cv::v_setall_u8(255);
      const cv::v_uint8x16 one = cv::v_setall_u8(1), low6 = cv::v_setall_u8(0x3f);
      const cv::v_uint8x16 vblack = cv::v_setall_u8((uint8_t) black_);
      const bool dark = params_.dark_threshold;
      for (; x + 16 <= n; x += 16) {
        const cv::v_uint8x16 mv = cv::v_load(m + x);
        cv::v_uint8x16 t = ci >= 0 ? mv - vc : mv + vc;
        if (dark) {  // max(m - c, m - 1 - (m - black) / 4), as the table
          const cv::v_uint8x16 above = mv - vblack;
          const cv::v_uint8x16 quarter = cv::v_reinterpret_as_u8(cv::v_reinterpret_as_u16(above) >> 2) & low6;
          t = cv::v_max(t, (mv - quarter) - one);
        }
        const cv::v_uint8x16 on = cv::v_load(g + x) <= t;
        cv::v_store(b + x, on & (k ? cv::v_load(k + x) : all));
      }
    }
#endif
    for (; x < n; ++x) b[x] = (g[x] <= lut[m[x]] && (!k || k[x])) ? 255 : 0;
  }
}

// The 0.5th percentile of a sparse sample of the image (every 4th pixel of every 4th row).
int UwArucoDetector::black_level(const cv::Mat &search) const {
  int hist[256] = {0}, n = 0;
  for (int y = 0; y < search.rows; y += 4) {
    const uint8_t *r = search.ptr<uint8_t>(y);
    for (int x = 0; x < search.cols; x += 4) ++hist[r[x]], ++n;
  }
  const int want = n / 200;
  int cum = 0;
  for (int v = 0; v < 256; ++v)
    if ((cum += hist[v]) > want) return v;
  return 255;
}

void UwArucoDetector::collect_candidates(const cv::Mat &gray, cv::Point2f to_full) {
  const int W = gray.cols, H = gray.rows;
  const double side = std::max(W, H);
  const double min_perimeter = params_.min_marker_perimeter_rate * side;
  const double max_perimeter = params_.max_marker_perimeter_rate * side;
  const float d = static_cast<float>(params_.min_distance_to_border);
  contours_.find(bordered_);  // (overwrites bordered_: each pass writes it anew)
  for (size_t k = 0; k < contours_.size(); ++k) {
    const cv::Point *c = contours_.points(k);
    const int count = contours_.length(k);
    const double n = static_cast<double>(count);
    if (n < min_perimeter || n > max_perimeter) continue;
    cv::approxPolyDP(cv::Mat(count, 1, CV_32SC2, const_cast<cv::Point *>(c)), approx_,
                     n * params_.polygonal_approx_accuracy_rate, true);
    if (approx_.size() != 4 || !cv::isContourConvex(approx_)) continue;
    const double min_side = n * params_.min_corner_distance_rate;
    bool ok = true;
    for (int i = 0; i < 4 && ok; ++i) {
      const cv::Point e = approx_[i] - approx_[(i + 1) % 4];
      ok = e.dot(e) >= min_side * min_side;
    }
    for (int i = 0; i < 4 && ok; ++i)
      ok = approx_[i].x >= d && approx_[i].y >= d && approx_[i].x <= W - 1 - d &&
           approx_[i].y <= H - 1 - d;
    if (!ok) continue;
    Candidate cand;
    // Pixel centres of the searched image mapped to the full frame's.
    for (int i = 0; i < 4; ++i)
      cand.quad[i] = cv::Point2f((approx_[i].x + 0.5f) * to_full.x - 0.5f, (approx_[i].y + 0.5f) * to_full.y - 0.5f);
    // Clockwise in image coordinates, as the decoder reads TL, TR, BR, BL.
    if (cross(cand.quad[0], cand.quad[1], cand.quad[2]) < 0.f) std::swap(cand.quad[1], cand.quad[3]);
    cand.perimeter = static_cast<float>(n * to_full.x);
    cand.area = 0.5f * (cross(cand.quad[0], cand.quad[1], cand.quad[2]) +
                        cross(cand.quad[0], cand.quad[2], cand.quad[3]));
    candidates_.push_back(cand);
  }
}

// Every candidate of every pass is read; overlapping readings are one physical marker
// (printed markers never overlap). The best reading gives the id (fewest corrected bits,
// then the widest decision margin); the biggest quad read as that id gives the corners.
void UwArucoDetector::decode_and_merge(const cv::Mat &gray, Markers &out) {
  found_.clear();
  rejected_.clear();
  for (const Candidate &c : candidates_) {
    auto quad = c.quad;
    Decoded d;
    if (!decoder_.decode(gray, quad, d)) {
      rejected_.push_back(c.quad);
      continue;
    }
    Found f;
    f.marker.id = d.id;
    f.marker.corners = quad;
    f.marker.hamming = d.hamming;
    f.marker.confidence = d.margin;
    f.perimeter = c.perimeter;
    f.area = c.area;
    f.order = static_cast<int>(&c - candidates_.data());
    found_.push_back(f);
  }
  // (std::sort with the candidate order as the last key: what stable_sort gives, without the
  // buffer stable_sort allocates.)
  std::sort(found_.begin(), found_.end(), [](const Found &a, const Found &b) {
    if (a.marker.hamming != b.marker.hamming) return a.marker.hamming < b.marker.hamming;
    if (a.marker.confidence != b.marker.confidence) return a.marker.confidence > b.marker.confidence;
    if (a.perimeter != b.perimeter) return a.perimeter > b.perimeter;
    return a.order < b.order;
  });
  out_area_.clear();
  for (const Found &f : found_) {
    // Decoding rotates the corners but keeps them clockwise, so inside_quad holds.
    const cv::Point2f cf = centroid(f.marker.corners);
    bool overlaps = false;
    for (size_t i = 0; i < out.size(); ++i) {
      Marker &a = out[i];
      if (inside_quad(a.corners, cf) || inside_quad(f.marker.corners, centroid(a.corners))) {
        overlaps = true;
        // The same marker seen by another pass: its corners come from the biggest quad,
        // the one on the border's outer edge; on a tie the later pass (as ArUco does).
        if (f.marker.id == a.id && (f.area > out_area_[i].first ||
                                    (f.area == out_area_[i].first && f.order > out_area_[i].second))) {
          a.corners = f.marker.corners;
          out_area_[i] = {f.area, f.order};
        }
        break;
      }
    }
    if (!overlaps) {
      out.push_back(f.marker);
      out_area_.push_back({f.area, f.order});
    }
  }
  // Rejected candidates: one per place (the biggest of those sharing a centre, as the
  // passes and the inner edge of a border give), none on a decoded marker.
  auto area = [](const Quad &q) {
    float a = 0;
    for (int k = 0; k < 4; ++k) a += q[k].x * q[(k + 1) % 4].y - q[(k + 1) % 4].x * q[k].y;
    return std::fabs(a) * 0.5f;
  };
  size_t kept = 0;
  for (size_t i = 0; i < rejected_.size(); ++i) {
    const Quad q = rejected_[i];
    const cv::Point2f c = centroid(q);
    bool on_marker = false;
    for (const Marker &m : out) on_marker = on_marker || inside_quad(m.corners, c);
    if (on_marker) continue;
    const float a = area(q);
    bool merged = false;
    for (size_t j = 0; j < kept && !merged; ++j) {
      const cv::Point2f d = centroid(rejected_[j]) - c;
      const float aj = area(rejected_[j]);
      if (d.dot(d) > 0.0625f * std::min(a, aj)) continue;
      merged = true;
      if (a > aj) rejected_[j] = q;
    }
    if (!merged) rejected_[kept++] = q;
  }
  rejected_.resize(kept);
}

void UwArucoDetector::refine_corners(const cv::Mat &gray, Markers &markers, cv::Point2f to_full) {
  const int cells = dict_->markerSize + 2;
  const cv::TermCriteria criteria(cv::TermCriteria::MAX_ITER | cv::TermCriteria::EPS,
                                  params_.subpix_max_iterations, params_.subpix_accuracy);
  for (Marker &m : markers) {
    double perimeter = 0;
    for (int i = 0; i < 4; ++i) perimeter += cv::norm(m.corners[i] - m.corners[(i + 1) % 4]);
    const double cell = perimeter / 4.0 / cells;
    // Below this the smallest window already reaches the next cells and JPEG blocks: the
    // contour corner is the better estimate (measured on gboriginal.jpg, docs/uwaruco.md).
    if (cell < params_.subpix_min_cell) continue;
    const int half = std::max(2, static_cast<int>(std::lround(params_.subpix_window_rate * cell)));
    refine_.assign(m.corners.begin(), m.corners.end());
    cv::cornerSubPix(gray, refine_, {half, half}, {-1, -1}, criteria);
    // A corner that moved further than the contour's own error slid along an edge or onto
    // the next cell's corner (small markers, blur, JPEG blocks): keep the contour's.
    const double max_shift = params_.subpix_max_shift * std::max(to_full.x, to_full.y);
    const double max_shift2 = max_shift * max_shift;
    const double far_shift = params_.subpix_max_shift_cell * cell, far_shift2 = far_shift * far_shift;
    std::array<cv::Point2f, 4> far = m.corners;
    bool any_far = false;
    for (int i = 0; i < 4; ++i) {
      const cv::Point2f q = refine_[i];
      const cv::Point2f d = q - m.corners[i];
      if (d.dot(d) <= max_shift2) {
        m.corners[i] = far[i] = q;
      } else if (d.dot(d) <= far_shift2) {
        far[i] = q;
        any_far = true;
      }
    }
    // The corners that moved further (more than the contour's own error, within the cell's
    // bound) are taken only when the marker still reads as itself on them, no worse.
    Decoded check;
    if (any_far && decoder_.measure(gray, far, m.id, check) && check.hamming <= m.hamming) m.corners = far;
  }
}

void UwArucoDetector::update_feedback(const cv::Mat &gray, const Markers &markers) {
  if (!params_.feedback) return;  // fixed thresholds, set by reset()
  next_ = UwArucoFeedback{};
  if (markers.empty()) return;
  double dimmest_max = 255, lowest_contrast = 255;
  const cv::Rect image(0, 0, gray.cols, gray.rows);
  for (const Marker &m : markers) {
    float x0 = m.corners[0].x, x1 = x0, y0 = m.corners[0].y, y1 = y0;
    for (const auto &p : m.corners) {
      x0 = std::min(x0, p.x); x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y); y1 = std::max(y1, p.y);
    }
    const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::floor(x0)), static_cast<int>(std::floor(y0))),
                                  cv::Point(static_cast<int>(std::ceil(x1)) + 1, static_cast<int>(std::ceil(y1)) + 1)) &
                         image;
    if (box.empty()) continue;
    double lo = 0, hi = 0;
    cv::minMaxLoc(gray(box), &lo, &hi);
    dimmest_max = std::min(dimmest_max, hi);
    lowest_contrast = std::min(lowest_contrast, hi - lo);
  }
  next_.masking = true;
  next_.brightness_threshold = std::min(params_.brightness_factor * dimmest_max, params_.brightness_cap);
  next_.noise_threshold = std::min(params_.noise_factor * lowest_contrast, params_.noise_cap);
}

void UwArucoDetector::detect(const cv::Mat &gray, Markers &out) {
  CV_Assert(gray.type() == CV_8UC1);
  out.clear();
  rejected_.clear();
  // No room for the smallest window and a quad: nothing to find, and nothing to follow.
  if (gray.cols < 8 || gray.rows < 8) {
    update_feedback(gray, out);
    return;
  }
  const UwArucoFeedback fb = next_;
  // Contours are searched in a downscaled copy of large frames (4x fewer pixels at 1080p);
  // bits and corners are read in the full frame.
  const int side = std::max(gray.cols, gray.rows);
  cv::Mat search = gray;
  if (params_.max_search_side > 0 && side > params_.max_search_side) {
    const double f = params_.max_search_side / static_cast<double>(side);
    const cv::Size size(std::max(8, static_cast<int>(std::lround(gray.cols * f))),
                        std::max(8, static_cast<int>(std::lround(gray.rows * f))));
    // Equal to cv::resize(INTER_AREA); whole factors (1080p: 2) are vectorised.
    imgproc::area_resize(gray, size, search_, area_scratch_);
    search = search_;
  }
  if (params_.search_blur > 1) {
    cv::blur(search, smooth_, cv::Size(params_.search_blur, params_.search_blur), cv::Point(-1, -1), cv::BORDER_REPLICATE);
    search = smooth_;
  }
  // Each axis its own factor: the search size is rounded per axis.
  const cv::Point2f to_full(static_cast<float>(gray.cols) / search.cols, static_cast<float>(gray.rows) / search.rows);
  const double scale = std::max(search.cols, search.rows) / static_cast<double>(params_.reference_side);
  if (fb.masking) {
    const int block = std::max(2, static_cast<int>(std::lround(params_.block_size * scale)));
    build_mask(search, fb, block);
  }
  if (params_.dark_threshold) {
    // m - min(c, 1 + (m - black) / 4) = max(m - c, m - 1 - (m - black) / 4), saturated.
    black_ = black_level(search);
    const uint8_t *base = threshold_lut_.ptr<uint8_t>();
    uint8_t *lut = frame_lut_.ptr<uint8_t>();
    for (int v = 0; v < 256; ++v) lut[v] = (uint8_t) std::max<int>(base[v], std::max(0, v - 1 - std::max(0, v - black_) / 4));
  }
  candidates_.clear();
  for (int w : params_.threshold_windows) {
    threshold_pass(search, scaled_window(w, scale), fb.masking);
    collect_candidates(search, to_full);
  }
  decode_and_merge(gray, out);
  if (params_.subpix) refine_corners(gray, out, to_full);
  update_feedback(gray, out);
}

}  // namespace uwar::detect
