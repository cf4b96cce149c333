#include "uwar/detect/quad_decoder.hpp"

#include <algorithm>
#include <cmath>

#include <apriltag/apriltag.h>

#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/board_recovery.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/marker_bits.hpp"
#include "uwar/error.hpp"

namespace uwar::detect {

namespace {

int otsu(const int *hist, int n) {
  double mu = 0;
  for (int i = 0; i < 256; ++i) mu += i * (double) hist[i];
  mu /= n;
  double mu1 = 0, q1 = 0, best = -1;
  int t = 0;
  for (int i = 0; i < 256; ++i) {
    const double p = hist[i] / (double) n;
    const double q1n = q1 + p;
    if (q1n > 1e-9 && q1n < 1 - 1e-9) {
      mu1 = (mu1 * q1 + i * p) / q1n;
      const double mu2 = (mu - q1n * mu1) / (1 - q1n);
      const double s = q1n * (1 - q1n) * (mu1 - mu2) * (mu1 - mu2);
      if (s > best) best = s, t = i;
    } else if (q1n > 1e-9) {
      mu1 = (mu1 * q1 + i * p) / q1n;
    }
    q1 = q1n;
  }
  return t;
}

inline float bilinear(const cv::Mat &g, float x, float y) {
  const int x0 = (int) std::floor(x), y0 = (int) std::floor(y);
  const float fx = x - x0, fy = y - y0;
  const int xa = std::clamp(x0, 0, g.cols - 1), xb = std::clamp(x0 + 1, 0, g.cols - 1);
  const int ya = std::clamp(y0, 0, g.rows - 1), yb = std::clamp(y0 + 1, 0, g.rows - 1);
  const uint8_t *ra = g.ptr<uint8_t>(ya), *rb = g.ptr<uint8_t>(yb);
  return (1 - fy) * ((1 - fx) * ra[xa] + fx * ra[xb]) + fy * ((1 - fx) * rb[xa] + fx * rb[xb]);
}

}  // namespace

void Codebook::finish(const std::vector<uint64_t> &upright) {
  const int n = nbits();
  const int W = grid_;
  // perm[r][i]: the upright bit read at position i when the quad is turned r quarter turns.
  std::vector<std::vector<int>> perm(4, std::vector<int>(n));
  for (int i = 0; i < n; ++i) {
    cv::Point c = cells_[i];
    for (int r = 0; r < 4; ++r) {
      int j = -1;
      for (int k = 0; k < n; ++k)
        if (cells_[k] == c) { j = k; break; }
      if (j < 0) throw Error("codebook '" + name_ + "': its bit layout is not symmetric under a quarter turn");
      perm[r][i] = j;
      c = cv::Point(W - 1 - c.y, c.x);
    }
  }
  codes_.assign(4 * upright.size(), 0);
  for (size_t id = 0; id < upright.size(); ++id)
    for (int r = 0; r < 4; ++r) {
      uint64_t v = 0;
      for (int i = 0; i < n; ++i) v |= ((upright[id] >> perm[r][i]) & 1ull) << i;
      codes_[4 * id + r] = v;
    }
}

std::shared_ptr<const Codebook> Codebook::from_aruco(const cv::aruco::Dictionary &dict,
                                                     const std::string &name) {
  const int n = dict.markerSize;
  if (n < 2 || n * n > 64) throw Error("dictionary '" + name + "': the quad decoder takes 2x2 to 8x8 markers");
  std::shared_ptr<Codebook> b(new Codebook());
  b->name_ = name;
  b->grid_ = n + 2;
  b->correction_ = dict.maxCorrectionBits;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) b->cells_.emplace_back(x + 1, y + 1);
  std::vector<uint64_t> upright(dict.bytesList.rows);
  for (int id = 0; id < dict.bytesList.rows; ++id) {
    const cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(dict.bytesList.row(id), n);
    uint64_t v = 0;
    for (int i = 0; i < n * n; ++i)
      if (bits.at<uint8_t>(i / n, i % n)) v |= 1ull << i;
    upright[id] = v;
  }
  b->finish(upright);
  return b;
}

std::shared_ptr<const Codebook> Codebook::from_apriltag(const apriltag_family &f) {
  if (f.nbits < 1 || f.nbits > 64) throw Error(std::string("AprilTag family '") + f.name + "' has more than 64 bits");
  std::shared_ptr<Codebook> b(new Codebook());
  b->name_ = f.name ? f.name : "";
  b->grid_ = f.width_at_border;
  b->reversed_border_ = f.reversed_border;
  b->correction_ = std::min(3, ((int) f.h - 1) / 2);
  for (uint32_t i = 0; i < f.nbits; ++i)
    b->cells_.emplace_back((int) (int32_t) f.bit_x[i], (int) (int32_t) f.bit_y[i]);
  std::vector<uint64_t> upright(f.ncodes);
  for (uint32_t id = 0; id < f.ncodes; ++id) {
    uint64_t v = 0;
    for (uint32_t i = 0; i < f.nbits; ++i)
      if ((f.codes[id] >> (f.nbits - 1 - i)) & 1ull) v |= 1ull << i;
    upright[id] = v;
  }
  b->finish(upright);
  return b;
}

std::shared_ptr<const Codebook> Codebook::resolve(const std::string &name, const std::string &file) {
  if (file.empty() && AprilTagFamily::is_native_name(name)) {
    auto fam = AprilTagFamily::native(name);
    return from_apriltag(*fam->get());
  }
  std::string family;
  auto dict = resolve_aruco_dictionary(name, file, &family);
  return from_aruco(*dict, family);
}

QuadDecodeParams relaxed_decode_params() {
  QuadDecodeParams p;
  p.correction_rate = 1.0;  // all the family corrects: the id (and rotation) is expected
  p.min_stddev = 2.5;
  p.max_border_error_rate = 0.3;
  p.normalize = true;
  return p;
}

QuadDecoder::QuadDecoder(std::shared_ptr<const Codebook> book, const QuadDecodeParams &params)
    : book_(std::move(book)), params_(params) {
  const int W = book_->grid();
  // Slots: the border ring, then every bit's cell.
  for (int y = 0; y < W; ++y)
    for (int x = 0; x < W; ++x)
      if (x == 0 || y == 0 || x == W - 1 || y == W - 1) {
        slot_cells_.emplace_back(x, y);
        slot_bit_.push_back(-1);
      }
  for (int i = 0; i < book_->nbits(); ++i) {
    slot_cells_.push_back(book_->cells()[i]);
    slot_bit_.push_back(i);
  }
}

int QuadDecoder::max_hamming() const {
  if (params_.max_hamming >= 0) return params_.max_hamming;
  return (int) (book_->correction() * params_.correction_rate);
}

bool QuadDecoder::read(const cv::Mat &gray, const Quad &quad, uint64_t &bits, float &margin) {
  raw_valid_ = false;
  if (!sample(gray, quad)) return false;
  if (keep_samples_) {
    raw_values_.assign(values_.begin(), values_.end());
    raw_cell_mean_.assign(cell_mean_.begin(), cell_mean_.end());
    raw_quad_ = quad;
    raw_valid_ = true;
  }
  return classify(bits, margin);
}

bool QuadDecoder::decode_from(const QuadDecoder &from, const Quad &quad, Marker &out) {
  if (!from.raw_valid_ || from.raw_quad_ != quad || from.book_ != book_ ||
      from.params_.samples_per_cell != params_.samples_per_cell || from.params_.cell_margin != params_.cell_margin)
    return false;
  values_.assign(from.raw_values_.begin(), from.raw_values_.end());
  cell_mean_.assign(from.raw_cell_mean_.begin(), from.raw_cell_mean_.end());
  uint64_t bits = 0;
  float margin = 0;
  if (!classify(bits, margin)) return false;
  return match(bits, margin, quad, out);
}

bool QuadDecoder::sample(const cv::Mat &gray, const Quad &quad) {
  CV_Assert(gray.type() == CV_8UC1);
  const int W = book_->grid();
  const cv::Point2f src[4] = {{0.f, 0.f}, {(float) W, 0.f}, {(float) W, (float) W}, {0.f, (float) W}};
  for (const auto &p : quad)
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return false;
  const cv::Matx33d h = quad_homography(src, quad.data());
  const int s = std::max(1, params_.samples_per_cell);
  const int nslots = (int) slot_cells_.size();
  values_.resize((size_t) nslots * s * s);
  cell_mean_.resize(nslots);
  const double lo = params_.cell_margin, span = 1.0 - 2 * params_.cell_margin;
  int inside = 0;
  for (int k = 0; k < nslots; ++k) {
    const cv::Point c = slot_cells_[k];
    float cell_sum = 0;
    for (int j = 0; j < s; ++j)
      for (int i = 0; i < s; ++i) {
        const double u = c.x + lo + span * (s == 1 ? 0.5 : (double) i / (s - 1));
        const double v = c.y + lo + span * (s == 1 ? 0.5 : (double) j / (s - 1));
        const double w = h(2, 0) * u + h(2, 1) * v + h(2, 2);
        if (!(std::fabs(w) > 1e-12)) return false;
        const double x = (h(0, 0) * u + h(0, 1) * v + h(0, 2)) / w;
        const double y = (h(1, 0) * u + h(1, 1) * v + h(1, 2)) / w;
        float val = 0;
        if (x >= -0.5 && y >= -0.5 && x <= gray.cols - 0.5 && y <= gray.rows - 0.5) {
          val = bilinear(gray, (float) x, (float) y);
          ++inside;
        }
        values_[(size_t) k * s * s + j * s + i] = val;
        cell_sum += val;
      }
    cell_mean_[k] = cell_sum / (s * s);
  }
  const int total = nslots * s * s;
  // A quad mostly outside the frame is not read.
  return inside >= total * 0.9;
}

bool QuadDecoder::classify(uint64_t &bits, float &margin) {
  const int W = book_->grid();
  const int s = std::max(1, params_.samples_per_cell);
  const int nslots = (int) slot_cells_.size();
  const int total = nslots * s * s;
  int hist[256] = {0};
  double sum = 0, sum2 = 0;
  if (params_.shading || params_.normalize) {
    // Both fits below start from the pattern guessed this way: the border ring its known
    // colour, the data cells above the quad's mean white; each round reclassifies them.
    const bool border_white = book_->reversed_border();
    double mean_all = 0;
    for (int k = 0; k < nslots; ++k) mean_all += cell_mean_[k];
    mean_all /= nslots;
    white_.resize(nslots);
    for (int k = 0; k < nslots; ++k) white_[k] = slot_bit_[k] < 0 ? border_white : cell_mean_[k] > mean_all;
  }
  if (params_.shading) {
    // log(cell mean + 1) = quadratic surface + d * white, fitted with the pattern as below;
    // the surface (without its constant) divided out of the samples.
    cv::Matx<double, 7, 1> coef = cv::Matx<double, 7, 1>::zeros();
    auto feat = [&](int k, bool w) {
      const double x = (slot_cells_[k].x + 0.5 - W * 0.5) / W, y = (slot_cells_[k].y + 0.5 - W * 0.5) / W;
      return cv::Matx<double, 7, 1>(1.0, x, y, x * x, x * y, y * y, w ? 1.0 : 0.0);
    };
    auto surface = [&](int k) {
      const auto f = feat(k, false);
      double v = 0;
      for (int i = 1; i < 6; ++i) v += coef(i) * f(i);
      return v;
    };
    for (int round = 0; round < 4; ++round) {
      cv::Matx<double, 7, 7> A = cv::Matx<double, 7, 7>::zeros();
      cv::Matx<double, 7, 1> rhs = cv::Matx<double, 7, 1>::zeros();
      for (int k = 0; k < nslots; ++k) {
        const auto f = feat(k, white_[k]);
        A += f * f.t();
        rhs += f * std::log(std::max(0.f, cell_mean_[k]) + 1.0);
      }
      if (!cv::solve(A, rhs, coef, cv::DECOMP_SVD)) break;
      const double mid = coef(0) + 0.5 * coef(6);
      bool changed = false;
      for (int k = 0; k < nslots; ++k) {
        if (slot_bit_[k] < 0) continue;
        const double flat = std::log(std::max(0.f, cell_mean_[k]) + 1.0) - surface(k);
        const bool w = coef(6) >= 0 ? flat > mid : flat < mid;
        changed = changed || w != (bool) white_[k];
        white_[k] = w;
      }
      if (!changed && round > 0) break;
    }
    double mean_surface = 0;
    for (int k = 0; k < nslots; ++k) mean_surface += surface(k);
    mean_surface /= nslots;
    for (int k = 0; k < nslots; ++k) {
      const float gain = (float) std::exp(mean_surface - surface(k));
      float cell_sum = 0;
      for (int q = 0; q < s * s; ++q) {
        float &v = values_[(size_t) k * s * s + q];
        v = (v + 1.f) * gain - 1.f;
        cell_sum += v;
      }
      cell_mean_[k] = cell_sum / (s * s);
    }
  } else if (params_.normalize) {
    // A linear illumination gradient a + b x + c y fitted together with the pattern: cell
    // mean = plane + d * white, the border ring taken as its known colour and the data
    // cells classified by the previous round (first: above the quad's mean). A plane
    // fitted to the means alone would be pulled by the pattern's own layout.
    cv::Vec4d coef(0, 0, 0, 0);
    for (int round = 0; round < 3; ++round) {
      cv::Matx44d A = cv::Matx44d::zeros();
      cv::Vec4d rhs(0, 0, 0, 0);
      for (int k = 0; k < nslots; ++k) {
        const cv::Vec4d f(1.0, slot_cells_[k].x + 0.5 - W * 0.5, slot_cells_[k].y + 0.5 - W * 0.5, white_[k] ? 1.0 : 0.0);
        A += f * f.t();
        rhs += f * (double) cell_mean_[k];
      }
      if (!cv::solve(A, rhs, coef, cv::DECOMP_SVD)) break;
      // Reclassify the data cells on the flattened means (midpoint of the two levels).
      const double mid = coef[0] + 0.5 * coef[3];
      bool changed = false;
      for (int k = 0; k < nslots; ++k) {
        if (slot_bit_[k] < 0) continue;
        const double flat = cell_mean_[k] - coef[1] * (slot_cells_[k].x + 0.5 - W * 0.5) -
                            coef[2] * (slot_cells_[k].y + 0.5 - W * 0.5);
        const bool w = coef[3] >= 0 ? flat > mid : flat < mid;
        changed = changed || w != (bool) white_[k];
        white_[k] = w;
      }
      if (!changed && round > 0) break;
    }
    for (int k = 0; k < nslots; ++k) {
      const double plane = coef[1] * (slot_cells_[k].x + 0.5 - W * 0.5) + coef[2] * (slot_cells_[k].y + 0.5 - W * 0.5);
      for (int q = 0; q < s * s; ++q) values_[(size_t) k * s * s + q] -= (float) plane;
      cell_mean_[k] -= (float) plane;
    }
  }
  for (int i = 0; i < total; ++i) {
    const int v = std::clamp((int) std::lround(values_[i]), 0, 255);
    ++hist[v];
    sum += v;
    sum2 += (double) v * v;
  }
  const double mean = sum / total;
  if (std::sqrt(std::max(0.0, sum2 / total - mean * mean)) < params_.min_stddev) return false;
  // Otsu's split, then the midpoint of the two classes' means (Otsu's criterion is flat
  // between two well separated modes: its first maximum would sit on the dark one).
  const int otsu_t = otsu(hist, total);
  double lo_sum = 0, hi_sum = 0;
  int lo_n = 0, hi_n = 0;
  for (int v = 0; v < 256; ++v) {
    if (v <= otsu_t) lo_sum += (double) v * hist[v], lo_n += hist[v];
    else hi_sum += (double) v * hist[v], hi_n += hist[v];
  }
  if (!lo_n || !hi_n) return false;
  const double t = 0.5 * (lo_sum / lo_n + hi_sum / hi_n);  // white: above
  double wsum = 0, bsum = 0;
  int whites = 0, blacks = 0, border_errors = 0, border_cells = 0;
  const bool border_white = book_->reversed_border();
  bits = 0;
  for (int k = 0; k < nslots; ++k) {
    const bool white = cell_mean_[k] > t;
    if (white) wsum += cell_mean_[k] - t, ++whites;
    else bsum += t - cell_mean_[k], ++blacks;
    if (slot_bit_[k] < 0) {
      ++border_cells;
      border_errors += white != border_white;
    } else if (white) {
      bits |= 1ull << slot_bit_[k];
    }
  }
  if (border_errors > params_.max_border_error_rate * border_cells) return false;
  margin = (float) std::min(whites ? wsum / whites : 0.0, blacks ? bsum / blacks : 0.0);
  if (params_.min_relative_margin > 0) {
    const double separation = (whites ? wsum / whites : 0.0) + (blacks ? bsum / blacks : 0.0);
    if (!(separation > 0) || margin < params_.min_relative_margin * separation) return false;
  }
  return margin >= params_.min_margin;
}

bool QuadDecoder::decode(const cv::Mat &gray, const Quad &quad, Marker &out) {
  uint64_t bits = 0;
  float margin = 0;
  if (!read(gray, quad, bits, margin)) return false;
  return match(bits, margin, quad, out);
}

bool QuadDecoder::match(uint64_t bits, float margin, const Quad &quad, Marker &out) const {
  const int limit = max_hamming();
  int best = 65, second = 65, best_id = -1, best_r = 0;
  const int n = book_->size();
  for (int id = 0; id < n; ++id)
    for (int r = 0; r < 4; ++r) {
      const int d = __builtin_popcountll(book_->code(id, r) ^ bits);
      if (d < best) {
        second = best;
        best = d, best_id = id, best_r = r;
      } else if (d < second) {
        second = d;
      }
    }
  if (best_id < 0 || best > limit || second == best) return false;
  out.id = best_id;
  for (int k = 0; k < 4; ++k) out.corners[k] = quad[(k + 4 - best_r) % 4];
  out.hamming = best;
  out.confidence = margin;
  return true;
}

bool QuadDecoder::decode_id(const cv::Mat &gray, const Quad &quad, int id, bool keep_rotation,
                            Marker &out) {
  if (id < 0 || id >= book_->size()) return false;
  uint64_t bits = 0;
  float margin = 0;
  if (!read(gray, quad, bits, margin)) return false;
  int best = 65, best_r = 0;
  for (int r = 0; r < (keep_rotation ? 1 : 4); ++r) {
    const int d = __builtin_popcountll(book_->code(id, r) ^ bits);
    if (d < best) best = d, best_r = r;
  }
  if (best > max_hamming()) return false;
  out.id = id;
  for (int k = 0; k < 4; ++k) out.corners[k] = quad[(k + 4 - best_r) % 4];
  out.hamming = best;
  out.confidence = margin;
  return true;
}

namespace {

// Centre of q inside the (clockwise or anticlockwise) quad m.
bool centre_inside(const Quad &m, cv::Point2f c) {
  int pos = 0, neg = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2f a = m[k], b = m[(k + 1) % 4];
    const float z = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    pos += z >= 0.f;
    neg += z <= 0.f;
  }
  return pos == 4 || neg == 4;
}

}  // namespace

RejectedRetry::RejectedRetry(std::shared_ptr<const Codebook> book, const RejectedRetryParams &params)
    : params_(params), decoder_(book, params.decode), shaded_(book, [&] {
        QuadDecodeParams p = params.decode;
        p.shading = true;
        p.min_margin = params.shading_min_margin;
        p.min_relative_margin = params.shading_min_relative_margin;
        return p;
      }()) {
  decoder_.keep_samples(params_.shading_fallback);
}

int RejectedRetry::retry(const cv::Mat &gray, const std::vector<Quad> &rejected, Markers &markers,
                         std::vector<Quad> *still_rejected) {
  CV_Assert(gray.type() == CV_8UC1);
  if (still_rejected) still_rejected->clear();
  int added = 0, tried = 0;
  const cv::Rect image(0, 0, gray.cols, gray.rows);
  uint8_t lut[256];
  int hist[256];
  for (const Quad &q0 : rejected) {
    bool ok = true;
    for (const auto &p : q0) ok = ok && std::isfinite(p.x) && std::isfinite(p.y);
    const cv::Point2f c = ok ? (q0[0] + q0[1] + q0[2] + q0[3]) * 0.25f : cv::Point2f();
    bool on_marker = false;
    for (const Marker &m : markers) on_marker = on_marker || (ok && centre_inside(m.corners, c));
    if (!ok || on_marker) continue;  // not a candidate any more (a marker found there)
    if (tried >= params_.max_quads) {
      if (still_rejected) still_rejected->push_back(q0);
      continue;
    }
    ++tried;
    float x0 = q0[0].x, x1 = x0, y0 = q0[0].y, y1 = y0;
    for (const auto &p : q0) {
      x0 = std::min(x0, p.x), x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
    }
    const float grow = (float) params_.margin * std::max(x1 - x0, y1 - y0) + 1.f;
    const cv::Rect roi = cv::Rect(cv::Point((int) std::floor(x0 - grow), (int) std::floor(y0 - grow)),
                                  cv::Point((int) std::ceil(x1 + grow) + 1, (int) std::ceil(y1 + grow) + 1)) &
                         image;
    bool decoded = false;
    if (roi.width >= 4 && roi.height >= 4) {
      // The region's own histogram and its percentiles.
      std::fill(hist, hist + 256, 0);
      for (int r = roi.y; r < roi.y + roi.height; ++r) {
        const uint8_t *p = gray.ptr<uint8_t>(r) + roi.x;
        for (int x = 0; x < roi.width; ++x) ++hist[p[x]];
      }
      const double n = (double) roi.area();
      int low = 0, high = 255;
      double cum = 0;
      bool have_low = false;
      for (int v = 0; v < 256; ++v) {
        cum += hist[v];
        if (!have_low && cum > params_.black / 100.0 * n) low = v, have_low = true;
        if (cum >= params_.white / 100.0 * n) {
          high = v;
          break;
        }
      }
      if (high - low >= params_.min_range) {
        const double gain = 255.0 / (high - low);
        for (int v = 0; v < 256; ++v) lut[v] = (uint8_t) std::clamp((int) std::lround((v - low) * gain), 0, 255);
        patch_.create(roi.height, roi.width, CV_8UC1);
        for (int r = 0; r < roi.height; ++r) {
          const uint8_t *p = gray.ptr<uint8_t>(roi.y + r) + roi.x;
          uint8_t *o = patch_.ptr<uint8_t>(r);
          for (int x = 0; x < roi.width; ++x) o[x] = lut[p[x]];
        }
        Quad q;
        for (int k = 0; k < 4; ++k) q[k] = q0[k] - cv::Point2f((float) roi.x, (float) roi.y);
        // Clockwise in image coordinates, as the decoder reads them.
        const cv::Point2f a = q[1] - q[0], b = q[2] - q[0];
        if (a.x * b.y - a.y * b.x < 0.f) std::swap(q[1], q[3]);
        Marker m;
        QuadDecoder *used = &decoder_;
        bool ok = decoder_.decode(patch_, q, m);
        // The shading model reads the samples the linear read took (sampling is most of a read).
        if (!ok && params_.shading_fallback) ok = (used = &shaded_)->decode_from(decoder_, q, m);
        if (ok) {
          if (params_.refine) refine_decoded_corners(patch_, *used, m.id, params_.refine_window_rate, m, refine_);
          for (auto &p : m.corners) p += cv::Point2f((float) roi.x, (float) roi.y);
          m.confidence = (float) (m.confidence / gain);
          m.flags |= kMarkerRecovered;
          markers.push_back(m);
          ++added;
          decoded = true;
        }
      }
    }
    if (!decoded && still_rejected) still_rejected->push_back(q0);
  }
  // Quads retried before a marker was decoded around them (its cells' outlines) are on it.
  if (added && still_rejected) {
    const size_t first_new = markers.size() - added;
    auto on_new = [&](const Quad &q) {
      const cv::Point2f c = (q[0] + q[1] + q[2] + q[3]) * 0.25f;
      for (size_t i = first_new; i < markers.size(); ++i)
        if (centre_inside(markers[i].corners, c)) return true;
      return false;
    };
    still_rejected->erase(std::remove_if(still_rejected->begin(), still_rejected->end(), on_new),
                          still_rejected->end());
  }
  return added;
}

}  // namespace uwar::detect
