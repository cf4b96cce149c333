#include "uwar/render/model.hpp"

#include <cfloat>
#include <cmath>
#include <fstream>
#include <sstream>

#include "uwar/io/files.hpp"
#include "uwar/error.hpp"

namespace uwar::render {

Model load_obj(const std::string &path, const cv::Scalar &bgr) {
  // A regular file of at most kMaxModelFileBytes (counted as read): a FIFO, device or sparse
  // giant is refused before it is read (uwar/io/files.hpp).
  std::istringstream in(io::read_regular_file(path, "model file", kMaxModelFileBytes));
  Model m;
  std::string line;
  int line_no = 0;
  std::vector<std::pair<int, std::vector<int>>> faces;  // line, raw indices
  auto fail = [&](const std::string &what) {
    throw Error("model file '" + path + "' line " + std::to_string(line_no) + ": " + what);
  };
  while (std::getline(in, line)) {
    ++line_no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ss(line);
    std::string kw;
    if (!(ss >> kw)) continue;
    if (kw == "v") {
      double x, y, z;
      // Metres as float: a finite double beyond float's range would become inf.
      const auto fits = [](double v) { return std::isfinite(v) && std::abs(v) <= FLT_MAX; };
      if (!(ss >> x >> y >> z) || !fits(x) || !fits(y) || !fits(z))
        fail("expected 'v x y z', got '" + io::excerpt(line) + "'");
      m.vertices.emplace_back((float) x, (float) y, (float) z);
    } else if (kw == "f") {
      std::vector<int> idx;
      std::string tok;
      while (ss >> tok) {
        char *end = nullptr;
        const long v = std::strtol(tok.c_str(), &end, 10);
        if (end == tok.c_str() || (*end != '\0' && *end != '/') || v == 0)
          fail("bad vertex reference '" + io::excerpt(tok) + "' in '" + io::excerpt(line) + "'");
        const long resolved = v > 0 ? v - 1 : (long) m.vertices.size() + v;
        if (resolved < 0 || resolved >= (long) m.vertices.size())
          fail("vertex " + std::to_string(v) + " is not defined (" + std::to_string(m.vertices.size()) + " so far)");
        idx.push_back((int) resolved);
      }
      if (idx.size() < 3) fail("a face needs at least 3 vertices: '" + io::excerpt(line) + "'");
      m.faces.push_back({idx, bgr});
    } else if (kw == "vn" || kw == "vt" || kw == "vp" || kw == "o" || kw == "g" || kw == "s" ||
               kw == "usemtl" || kw == "mtllib" || kw == "l") {
      continue;
    } else {
      fail("unknown statement '" + io::excerpt(kw) + "'");
    }
  }
  if (m.faces.empty()) throw Error("model file '" + path + "': no faces ('f' lines)");
  return m;
}

namespace {

// A box without its bottom; its top face is left out (covered by what stands on it) or split into tiles x tiles
// pieces, so that depth ordering by face centre stays right for what stands on it.
void add_box(Model &m, cv::Point3f lo, cv::Point3f hi, cv::Scalar bgr, int top_tiles = 1) {
  const int b = (int) m.vertices.size();
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z);
  // No bottom face: it rests on what is below it and, painted by its centre, would cover
  // faces behind it.
  const int quads[4][4] = {{0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto &q : quads) m.faces.push_back({{b + q[0], b + q[1], b + q[2], b + q[3]}, bgr});
  if (top_tiles <= 0) return;
  const int t = (int) m.vertices.size(), n = top_tiles;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.vertices.emplace_back(lo.x + (hi.x - lo.x) * i / n, lo.y + (hi.y - lo.y) * j / n, hi.z);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int v = t + j * (n + 1) + i;
      m.faces.push_back({{v, v + 1, v + n + 2, v + n + 1}, bgr});
    }
}

void add_column(Model &m, float x, float y, float z0, float z1, float r, cv::Scalar bgr) {
  const int n = 8, b = (int) m.vertices.size();
  for (int i = 0; i < n; ++i) {
    const double a = 2 * CV_PI * i / n;
    m.vertices.emplace_back(x + r * (float) std::cos(a), y + r * (float) std::sin(a), z0);
    m.vertices.emplace_back(x + r * (float) std::cos(a), y + r * (float) std::sin(a), z1);
  }
  Model::Face top{{}, bgr};
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    m.faces.push_back({{b + 2 * i, b + 2 * j, b + 2 * j + 1, b + 2 * i + 1}, bgr});
    top.vertices.push_back(b + 2 * i + 1);
  }
  m.faces.push_back(top);
}

}  // namespace

Model default_villa() {
  Model m;
  const cv::Scalar stone(170, 190, 200), marble(235, 240, 242), ochre(90, 160, 210), terracotta(50, 80, 180);
  const float half = 0.30f;
  add_box(m, {-half, -half, 0.f}, {half, half, 0.03f}, stone, 8);            // floor slab
  add_box(m, {-0.15f, -0.13f, 0.03f}, {0.15f, 0.13f, 0.25f}, ochre, 0);      // cella walls
  const float c = 0.26f;                                                     // colonnade
  for (int i = 0; i < 4; ++i) {
    const float t = -c + i * (2 * c / 3);
    add_column(m, t, -c, 0.03f, 0.25f, 0.018f, marble);
    add_column(m, t, c, 0.03f, 0.25f, 0.018f, marble);
    if (i > 0 && i < 3) {
      add_column(m, -c, t, 0.03f, 0.25f, 0.018f, marble);
      add_column(m, c, t, 0.03f, 0.25f, 0.018f, marble);
    }
  }
  add_box(m, {-half, -half, 0.25f}, {half, half, 0.28f}, marble, 0);        // entablature, roofed
  // Gabled roof, ridge along X.
  const int b = (int) m.vertices.size();
  const float z0 = 0.28f, z1 = 0.40f;
  m.vertices.insert(m.vertices.end(), {{-half, -half, z0}, {half, -half, z0}, {half, half, z0},
                                       {-half, half, z0}, {-half, 0, z1}, {half, 0, z1}});
  m.faces.push_back({{b + 0, b + 1, b + 5, b + 4}, terracotta});  // south slope
  m.faces.push_back({{b + 2, b + 3, b + 4, b + 5}, terracotta});  // north slope
  m.faces.push_back({{b + 3, b + 0, b + 4}, marble});             // west gable
  m.faces.push_back({{b + 1, b + 2, b + 5}, marble});             // east gable
  return m;
}

}  // namespace uwar::render
