// uwar::IdSet: the detectors' `ids` filter text, parsed and asked (lib/core, no GStreamer).
#include <climits>

#include <gtest/gtest.h>

#include "uwar/detect/id_set.hpp"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"

using uwar::detect::IdSet;

TEST(IdSet, EmptyTextKeepsEveryId) {
  for (const char *t : {"", " ", "\t "}) {
    const IdSet s = IdSet::parse(t);
    EXPECT_TRUE(s.all()) << "'" << t << "'";
    EXPECT_TRUE(s.contains(0));
    EXPECT_TRUE(s.contains(INT_MAX));
  }
}

TEST(IdSet, RangesAndSingleIdsAreKeptAndNothingElse) {
  const IdSet s = IdSet::parse("0-8,21");
  EXPECT_FALSE(s.all());
  for (int id = 0; id <= 8; ++id) EXPECT_TRUE(s.contains(id)) << id;
  EXPECT_TRUE(s.contains(21));
  for (int id : {-1, 9, 20, 22, 1000, INT_MAX}) EXPECT_FALSE(s.contains(id)) << id;
}

TEST(IdSet, BlanksOrderAndOverlapDoNotMatter) {
  const IdSet s = IdSet::parse(" 21 , 5 - 8,0-4, 7 ,9");
  const std::vector<std::pair<int, int>> want{{0, 9}, {21, 21}};
  EXPECT_EQ(s.ranges(), want);
  EXPECT_TRUE(IdSet::parse("2147483647").contains(INT_MAX));
}

TEST(IdSet, MalformedTextIsRefusedNamingTheItem) {
  const std::pair<const char *, const char *> bad[] = {
      {"a", "'a' is not an id"},           {"1,,2", "'' is empty"},
      {"1,2,", "ends in a comma"},         {",1", "'' is empty"},
      {"8-0", "'8-0' runs backwards"},     {"-3", "'-3' is not a range"},
      {"1-", "'1-' is not a range"},       {"1-2-3", "'1-2-3' is not a range"},
      {"2147483648", "is not an id"},      {"1.5", "'1.5' is not an id"},
      {"0x10", "is not an id"},            {"+4", "'+4' is not an id"},
  };
  for (const auto &b : bad) {
    try {
      IdSet::parse(b.first);
      ADD_FAILURE() << "'" << b.first << "' was accepted";
    } catch (const uwar::Error &e) {
      EXPECT_NE(std::string(e.what()).find(b.second), std::string::npos) << b.first << ": " << e.what();
    }
  }
}
