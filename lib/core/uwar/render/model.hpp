// The virtual object of the overlay: a polygon mesh with a colour per face, read from a
// Wavefront OBJ file or built procedurally (the default colonnaded villa).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/marker.hpp"

namespace uwar::render {

struct Model {
  struct Face {
    std::vector<int> vertices;  // indices into Model::vertices, counter-clockwise seen from outside
    cv::Scalar bgr;             // base colour, shaded when drawn
  };
  std::vector<cv::Point3f> vertices;  // metres, +Z up out of the board
  std::vector<Face> faces;
};

// Reads "v x y z" and "f i j k ..." lines (i, i/t, i//n, i/t/n, negative indices); other
// statements (vn, vt, o, g, s, usemtl, mtllib, l) are ignored. Throws uwar::Error naming the
// file and the line for a missing file, a malformed v/f line or an index out of range
// (quoting at most 60 characters of it). Only a regular file of at most kMaxModelFileBytes is
// read (uwar::FileError otherwise, uwar/io/files.hpp).
constexpr size_t kMaxModelFileBytes = 256u << 20;
Model load_obj(const std::string &path, const cv::Scalar &bgr = cv::Scalar(180, 200, 215));

// A small villa with a colonnade standing on the board: floor slab, inner walls, columns,
// entablature and a gabled roof; footprint 0.6 x 0.6 m centred on the origin, 0.4 m high.
Model default_villa();

}  // namespace uwar::render
