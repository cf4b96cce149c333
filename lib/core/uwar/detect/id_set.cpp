#include "uwar/detect/id_set.hpp"

#include <algorithm>
#include <cctype>
#include <climits>
#include <cstdlib>
#include <sstream>

#include "uwar/error.hpp"
#include "uwar/marker.hpp"

namespace uwar::detect {

namespace {

std::string trim(const std::string &s) {
  const auto b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

// A non-negative decimal id, or -1.
long parse_id(const std::string &s) {
  if (s.empty() || s.size() > 10) return -1;
  for (char c : s)
    if (!std::isdigit((unsigned char) c)) return -1;
  const long v = std::strtol(s.c_str(), nullptr, 10);
  return v <= INT_MAX ? v : -1;
}

}  // namespace

IdSet IdSet::parse(const std::string &text) {
  IdSet out;
  if (trim(text).empty()) return out;
  std::stringstream ss(text);
  std::string item;
  std::vector<std::pair<int, int>> r;
  while (std::getline(ss, item, ',')) {
    const std::string t = trim(item);
    const auto bad = [&](const std::string &why) {
      return Error("ids '" + text + "': item '" + t + "' " + why +
                   " (expected ids and ranges like '0-8,21', ids 0.." + std::to_string(INT_MAX) + ")");
    };
    if (t.empty()) throw bad("is empty");
    const auto dash = t.find('-');
    long a, b;
    if (dash == std::string::npos) {
      a = b = parse_id(t);
      if (a < 0) throw bad("is not an id");
    } else {
      a = parse_id(trim(t.substr(0, dash)));
      b = parse_id(trim(t.substr(dash + 1)));
      if (a < 0 || b < 0) throw bad("is not a range A-B of ids");
      if (a > b) throw bad("runs backwards");
    }
    r.emplace_back((int) a, (int) b);
  }
  if (text.find_last_not_of(" \t") == text.rfind(',')) throw Error("ids '" + text + "': ends in a comma");
  std::sort(r.begin(), r.end());
  for (const auto &p : r) {
    if (!out.ranges_.empty() && (long) p.first <= (long) out.ranges_.back().second + 1)
      out.ranges_.back().second = std::max(out.ranges_.back().second, p.second);
    else
      out.ranges_.push_back(p);
  }
  return out;
}

bool IdSet::contains(int id) const {
  if (ranges_.empty()) return true;
  auto it = std::upper_bound(ranges_.begin(), ranges_.end(), std::make_pair(id, INT_MAX));
  if (it == ranges_.begin()) return false;
  --it;
  return id >= it->first && id <= it->second;
}

}  // namespace uwar::detect
