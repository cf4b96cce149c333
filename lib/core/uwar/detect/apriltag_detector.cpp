#include "uwar/detect/apriltag_detector.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagCircle21h7.h>
#include <apriltag/tagCircle49h12.h>
#include <apriltag/tagCustom48h12.h>
#include <apriltag/tagStandard41h12.h>
#include <apriltag/tagStandard52h13.h>

#include "uwar/detect/dictionary.hpp"
#include "uwar/error.hpp"

namespace uwar::detect {
namespace {

struct NativeFamily {
  const char *name;
  apriltag_family_t *(*create)();
  void (*destroy)(apriltag_family_t *);
};

const NativeFamily kNative[] = {
    {"tag36h11", tag36h11_create, tag36h11_destroy},
    {"tag25h9", tag25h9_create, tag25h9_destroy},
    {"tag16h5", tag16h5_create, tag16h5_destroy},
    {"tagStandard41h12", tagStandard41h12_create, tagStandard41h12_destroy},
    {"tagStandard52h13", tagStandard52h13_create, tagStandard52h13_destroy},
    {"tagCircle21h7", tagCircle21h7_create, tagCircle21h7_destroy},
    {"tagCircle49h12", tagCircle49h12_create, tagCircle49h12_destroy},
    {"tagCustom48h12", tagCustom48h12_create, tagCustom48h12_destroy},
};

}  // namespace

int native_family_size(const std::string &name) {
  for (const NativeFamily &n : kNative)
    if (name == n.name) {
      apriltag_family_t *f = n.create();
      const int size = (int) f->ncodes;
      n.destroy(f);
      return size;
    }
  return -1;
}

namespace {

// Entries of libapriltag's quick-decode table for hamming limit h (quick_decode_init).
long long decode_table_entries(long long ncodes, long long nbits, int h) {
  long long per_code = 1;
  if (h >= 1) per_code += nbits;
  if (h >= 2) per_code += nbits * (nbits - 1);
  if (h >= 3) per_code += nbits * (nbits - 1) * (nbits - 2);
  return 3 * ncodes * per_code;
}

// The largest h <= limit whose decode table fits the budget.
int fit_hamming(const apriltag_family_t *f, int limit) {
  int h = std::clamp(limit, 0, 3);
  while (h > 0 && decode_table_entries(f->ncodes, f->nbits, h) > kMaxDecodeTableEntries) --h;
  return h;
}

// Frees a family we built ourselves (all fields malloc'ed, as libapriltag's are).
void destroy_own(apriltag_family_t *f) {
  if (!f) return;
  free(f->codes);
  free(f->bit_x);
  free(f->bit_y);
  free(f->name);
  free(f);
}

std::string joined(const std::vector<std::string> &names) {
  std::string s;
  for (const auto &n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// The size of the image libapriltag searches quads on (image_u8_decimate's arithmetic).
cv::Size quad_image_size(cv::Size full, float decimate) {
  if (decimate <= 1) return full;
  if (decimate == 1.5f) return {full.width / 3 * 2, full.height / 3 * 2};
  const int f = (int) decimate;
  return {1 + (full.width - 1) / f, 1 + (full.height - 1) / f};
}

}  // namespace

AprilTagFamily::~AprilTagFamily() {
  if (destroy_) destroy_(family_);
  else destroy_own(family_);
}

const std::vector<std::string> &AprilTagFamily::native_names() {
  static const auto &names = *new std::vector<std::string>([] {
    std::vector<std::string> v;
    for (const auto &n : kNative) v.push_back(n.name);
    return v;
  }());
  return names;
}

bool AprilTagFamily::is_native_name(const std::string &name) {
  for (const auto &n : kNative)
    if (name == n.name) return true;
  return false;
}

std::unique_ptr<AprilTagFamily> AprilTagFamily::native(const std::string &name) {
  for (const auto &n : kNative) {
    if (name != n.name) continue;
    std::unique_ptr<AprilTagFamily> fam(new AprilTagFamily());
    fam->family_ = n.create();
    fam->destroy_ = n.destroy;
    fam->name_ = name;
    // A code family of minimum distance h corrects (h - 1) / 2 bits unambiguously.
    fam->hamming_limit_ = fit_hamming(fam->family_, (int) (fam->family_->h - 1) / 2);
    return fam;
  }
  throw Error("unknown AprilTag family '" + name + "' (known: " + joined(native_names()) + ")");
}

std::vector<cv::Point> AprilTagFamily::quadrant_order(int n) {
  // Quadrant 0 is the top triangle (rows from the border inwards, left to right); the
  // other three are it turned by quarter turns clockwise (x, y) -> (n + 1 - y, x). This is
  // the layout of libapriltag's own tag16h5/tag25h9/tag36h11.
  std::vector<cv::Point> q0;
  for (int y = 1; y <= n / 2; ++y)
    for (int x = y; x <= n - y; ++x) q0.emplace_back(x, y);
  std::vector<cv::Point> order;
  order.reserve(n * n);
  for (int r = 0; r < 4; ++r)
    for (cv::Point p : q0) {
      for (int k = 0; k < r; ++k) p = cv::Point(n + 1 - p.y, p.x);
      order.push_back(p);
    }
  if (n % 2 == 1) order.emplace_back(n / 2 + 1, n / 2 + 1);  // the centre cell: the last bit
  return order;
}

std::unique_ptr<AprilTagFamily> AprilTagFamily::from_aruco(const cv::aruco::Dictionary &dict,
                                                           const std::string &name) {
  const int n = dict.markerSize;
  const int ncodes = dict.bytesList.rows;
  // libapriltag keeps a code in 64 bits and masks with (1 << nbits) - 1.
  if (n < 2 || n > 7)
    throw Error("dictionary '" + name + "' has " + std::to_string(n) + "x" + std::to_string(n) +
                " markers: the AprilTag detector takes 2x2 to 7x7");
  // Its decode table stores ids in 16 bits.
  if (ncodes < 1 || ncodes > 65535)
    throw Error("dictionary '" + name + "' has " + std::to_string(ncodes) +
                " markers: the AprilTag detector takes 1 to 65535");

  const std::vector<cv::Point> order = quadrant_order(n);
  apriltag_family_t *f = static_cast<apriltag_family_t *>(calloc(1, sizeof(apriltag_family_t)));
  std::unique_ptr<AprilTagFamily> fam(new AprilTagFamily());
  fam->family_ = f;
  fam->name_ = name;
  f->ncodes = ncodes;
  f->nbits = n * n;
  f->width_at_border = n + 2;
  f->total_width = n + 4;
  f->reversed_border = false;
  f->h = 2 * dict.maxCorrectionBits + 1;
  f->name = strdup(name.c_str());
  f->codes = static_cast<uint64_t *>(calloc(ncodes, sizeof(uint64_t)));
  f->bit_x = static_cast<uint32_t *>(calloc(f->nbits, sizeof(uint32_t)));
  f->bit_y = static_cast<uint32_t *>(calloc(f->nbits, sizeof(uint32_t)));
  if (!f->name || !f->codes || !f->bit_x || !f->bit_y) throw std::bad_alloc();
  for (size_t i = 0; i < order.size(); ++i) {
    f->bit_x[i] = order[i].x;
    f->bit_y[i] = order[i].y;
  }
  // Codes are read most significant bit first in bit order, white = 1 (as libapriltag's).
  for (int id = 0; id < ncodes; ++id) {
    const cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(dict.bytesList.row(id), n);
    uint64_t code = 0;
    for (const cv::Point &p : order) code = (code << 1) | (bits.at<uint8_t>(p.y - 1, p.x - 1) ? 1u : 0u);
    f->codes[id] = code;
  }
  // Beyond maxCorrectionBits two markers (or rotations) can be confused: no false ids.
  fam->hamming_limit_ = fit_hamming(f, dict.maxCorrectionBits);
  return fam;
}

std::unique_ptr<AprilTagFamily> AprilTagFamily::resolve(const std::string &name,
                                                        const std::string &file,
                                                        std::string *family) {
  if (file.empty() && is_native_name(name)) {
    if (family) *family = name;
    return native(name);
  }
  if (file.empty() && !is_aruco_dictionary_name(name))
    throw Error("unknown dictionary '" + name + "' (AprilTag families: " + joined(native_names()) +
                "; ArUco dictionaries: " + joined(aruco_dictionary_names()) + ")");
  std::string reported;
  auto dict = resolve_aruco_dictionary(name, file, &reported);
  if (family) *family = reported;
  return from_aruco(*dict, file.empty() ? name : file);
}

AprilTagDetector::AprilTagDetector(std::unique_ptr<AprilTagFamily> family,
                                   const AprilTagParams &params)
    : family_(std::move(family)) {
  hamming_ = std::min(std::max(params.max_hamming, 0), family_->hamming_limit());
  td_ = apriltag_detector_create();
  apriltag_detector_add_family_bits(td_, family_->get(), hamming_);
  td_->nthreads = std::max(params.threads, 1);
  update(params);
}

void AprilTagDetector::update(const AprilTagParams &params) {
  td_->quad_decimate = std::max(params.quad_decimate, 1.0f);
  td_->quad_sigma = params.quad_sigma;
  td_->refine_edges = params.refine_edges;
  td_->decode_sharpening = params.decode_sharpening;
  /* threads is kept: a new count would make libapriltag start a new pool (see the .hpp). */
}

AprilTagDetector::~AprilTagDetector() {
  // The detector first (it frees the family's decode table), then the family.
  apriltag_detector_destroy(td_);
}

void AprilTagDetector::detect(const cv::Mat &gray, Markers &out) {
  out.clear();
  CV_Assert(gray.type() == CV_8UC1);
  // No tag fits in fewer pixels than its total width.
  const int min_side = family_->get()->total_width;
  if (gray.cols < min_side || gray.rows < min_side) return;
  // libapriltag 3.3 crashes in its thresholding when the quad image (after decimation)
  // has fewer than 3 rows or no column (measured on every size up to 70x70).
  const cv::Size quad = quad_image_size(gray.size(), td_->quad_decimate);
  if (quad.height < 3 || quad.width < 1) return;
  // ... and aborts the process (assert(w < 32768) in its quad thresholding) when a side of
  // the quad image is 32768 px or more: refused with the reason instead.
  if (quad.width >= kMaxAprilTagQuadSide || quad.height >= kMaxAprilTagQuadSide)
    throw Error("AprilTag cannot search a " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                " frame at quad-decimate=" + std::to_string(td_->quad_decimate) + ": libapriltag takes sides below " +
                std::to_string(kMaxAprilTagQuadSide) + " px after decimation (this one is " +
                std::to_string(quad.width) + "x" + std::to_string(quad.height) + "); raise quad-decimate or scale the frame down");
  // A view, no copy: libapriltag reads the image, and decimates into a copy. But it blurs
  // (quad_sigma) the full-resolution image in place when it does not decimate: then it
  // gets a copy in our scratch (its refinement and decoding also see the blurred one,
  // as in libapriltag itself).
  const cv::Mat *src = &gray;
  if (td_->quad_sigma != 0 && td_->quad_decimate <= 1) {
    gray.copyTo(blur_scratch_);
    src = &blur_scratch_;
  }
  image_u8_t im{src->cols, src->rows, static_cast<int32_t>(src->step[0]),
                const_cast<uint8_t *>(src->ptr<uint8_t>())};
  zarray_t *dets = apriltag_detector_detect(td_, &im);
  const int count = zarray_size(dets);
  out.reserve(count);
  for (int i = 0; i < count; ++i) {
    apriltag_detection_t *det;
    zarray_get(dets, i, &det);
    Marker m;
    m.id = det->id;
    // libapriltag puts pixel centres at +0.5 (a pixel spans [x, x+1)); uwar at integers.
    for (int k = 0; k < 4; ++k)
      m.corners[k] = cv::Point2f((float) det->p[3 - k][0] - 0.5f, (float) det->p[3 - k][1] - 0.5f);
    m.hamming = det->hamming;
    m.confidence = det->decision_margin;
    out.push_back(m);
  }
  apriltag_detections_destroy(dets);
}

}  // namespace uwar::detect
