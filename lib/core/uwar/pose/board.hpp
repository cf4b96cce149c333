// Multi-marker targets: grid boards, the presets of the chapter, and board files.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/marker.hpp"

namespace uwar::pose {

// A rigid set of markers. Board frame: metres, X right and Y up as printed, +Z out of the
// board towards the viewer; a grid board has its origin in its centre. Corners are in
// marker order (top-left, top-right, bottom-right, bottom-left as printed).
struct Board {
  std::string name;
  std::string family;  // dictionary its markers belong to; "" = any
  std::map<int, std::array<cv::Point3f, 4>> markers;
  bool planar = true;  // every corner has z == 0
};

// Markers in a built-in ArUco dictionary (DICT_6X6_50: 50) or libapriltag family
// (tag36h11: 587); -1 for another name (a custom dictionary file's).
int family_size(const std::string &family);
// Throws uwar::Error, prefixed with `where`, when `family` is not empty and names no family
// markers are reported under: a built-in ArUco dictionary (DICT_6X6_50, ...), a libapriltag
// family (tag36h11, ...) or a custom dictionary file's base name (*.yml, *.yaml, *.xml,
// *.json). The message lists the known names. A board naming another family never matches.
void check_family_name(const std::string &family, const std::string &where);
// Throws uwar::Error, prefixed with `where`, when the board names a built-in family and has
// ids beyond it: those markers would never be detected (a board file, a grid's first id).
void check_ids_in_family(const Board &b, const std::string &where);

// columns x rows markers of `length` metres with `separation` metres between them, ids from
// first_id row by row from the top-left. Throws uwar::Error for a non-positive size, and for
// ids beyond `family` when it is a built-in one (check_ids_in_family).
Board grid_board(const std::string &name, int columns, int rows, double length, double separation,
                 int first_id, const std::string &family);
// "baiae": 3x3 DICT_6X6_50 markers of 0.19 m, 0.05 m apart, ids 0-8 (the Villa a Protiro
// site); "sheet": the chapter's A4 sheet, 3 columns x 2 rows of 0.07 m markers 0.01 m apart.
Board preset_board(const std::string &name);
// YAML/XML/JSON (uwar/io/storage_file.hpp): either "markers: [{id, corners: [[x,y,z] x4]}]" for one board, or
// "boards: [{name, dictionary (optional), markers: [...]}]" for several. Throws uwar::Error
// naming the file and the entry at fault.
std::vector<Board> load_board_file(const std::string &path);

// "0:0.19,7:0.15" -> {0: 0.19, 7: 0.15}; throws uwar::Error naming a bad entry.
std::map<int, double> parse_marker_lengths(const std::string &text);

}  // namespace uwar::pose
