// Text made safe to print, and the rule for readable names (object names have
// their own cases in service_parts_test).
#include "grasp/text_escape.h"

#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "expect_invalid.h"

namespace grasp {
namespace {

using testing::ExpectInvalid;

TEST(TextEscapeTest, ControlsAndInvisiblesAreWrittenOut) {
  EXPECT_EQ(EscapeControls("mug"), "mug");
  EXPECT_EQ(EscapeControls("Tasse \xc3\x9c"), "Tasse \xc3\x9c");  // text stays text
  EXPECT_EQ(EscapeControls("a\nb\x1b[2J"), "a\\x0ab\\x1b[2J");
  EXPECT_EQ(EscapeControls("caf\xe9"), "caf\\xe9");  // not UTF-8: per byte
  // A right-to-left override reorders what follows on a terminal; a line
  // separator breaks the line; U+FFFF is no character.
  EXPECT_EQ(EscapeControls("gum\xe2\x80\xae" "exe.stl"), "gum\\u{202E}exe.stl");
  EXPECT_EQ(EscapeControls("a\xe2\x80\xa8" "b"), "a\\u{2028}b");
  EXPECT_EQ(EscapeControls("x\xef\xbf\xbf"), "x\\u{FFFF}");
  EXPECT_EQ(EscapeControls("t\xf3\xa0\x80\x81"), "t\\u{E0001}");
  // Joiners and emoji selectors stay: they neither reorder nor break a line.
  EXPECT_EQ(EscapeControls("\xe2\x98\x9d\xef\xb8\x8f"), "\xe2\x98\x9d\xef\xb8\x8f");
  EXPECT_EQ(EscapeControls("a\xe2\x80\x8d" "b"), "a\xe2\x80\x8d" "b");
  EXPECT_EQ(EscapeControls("a\xe2\x80\x8b" "b"), "a\\u{200B}b");  // a zero-width space does not
  // Quotes and backslashes only where the text is shown in quotes.
  EXPECT_EQ(EscapeControls("a\"b\\c"), "a\"b\\c");
  EXPECT_EQ(EscapeName("a\"b\\c"), "a\\x22b\\x5cc");
}

TEST(TextEscapeTest, ReadableNamesHonourTheirLimit) {
  EXPECT_NO_THROW(CheckReadableName(std::string(32, 'f'), 32, "finger 0 name"));
  ExpectInvalid([] { CheckReadableName(std::string(33, 'f'), 32, "finger 0 name"); },
                "finger 0 name \"" + std::string(33, 'f') + "\": 33 bytes long, more than the limit of 32");
  ExpectInvalid([] { CheckReadableName("th\xe2\x80\xae" "umb", 32, "finger 2 name"); },
                "finger 2 name \"th\\u{202E}umb\": invisible format character U+202E at byte 2");
  ExpectInvalid([] { CheckReadableName("", 32, "finger 1 name"); }, "finger 1 name \"\": a name must not be empty");
  ExpectInvalid([] { CheckReadableName("ring\xef\xbf\xbf", 32, "finger 3 name"); }, "noncharacter U+FFFF at byte 4");
  ExpectInvalid([] { CheckReadableName("\xcc\x81ring", 32, "finger 3 name"); }, "begins with the combining mark U+0301");
  // A finger name in Persian ("index", with its zero-width non-joiner) and an emoji.
  EXPECT_NO_THROW(CheckReadableName("\xd8\xa7\xd8\xb4\xd8\xa7\xd8\xb1\xd9\x87\xe2\x80\x8c\xd8\xa7\xdb\x8c", 32, "finger 1 name"));
  EXPECT_NO_THROW(CheckReadableName("\xe2\x98\x9d\xef\xb8\x8f", 32, "finger 1 name"));
}

}  // namespace
}  // namespace grasp
