// A set of marker ids written as ranges, "0-8,21" (the detectors' `ids` property):
// parsed and checked once, then asked per marker.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace uwar::detect {

class IdSet {
 public:
  // Empty text (or only blanks) = every id. Items are "N" or "A-B" (A <= B), separated by
  // commas, blanks around them allowed; ids are 0 .. INT_MAX. Throws uwar::Error naming the
  // item and what is wrong with it.
  static IdSet parse(const std::string &text);

  bool all() const { return ranges_.empty(); }
  bool contains(int id) const;
  // The ranges, sorted and merged (for tests and messages).
  const std::vector<std::pair<int, int>> &ranges() const { return ranges_; }

 private:
  std::vector<std::pair<int, int>> ranges_;  // inclusive, sorted, disjoint, not adjacent
};

}  // namespace uwar::detect
