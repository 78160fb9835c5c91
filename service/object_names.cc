#include "object_names.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <stdexcept>

#include "grasp/text_escape.h"

namespace grasp::service {

using internal::IsControl;
using internal::NextCodePoint;

namespace {

// Invisible characters that change how text around them looks (Unicode's format
// characters and separators): two names that differ only in them look alike.
// So are tags (U+E0000..E007F), variation selectors, the combining grapheme
// joiner U+034F, the Mongolian free variation selectors and the Hangul fillers.
bool IsInvisibleFormat(std::int32_t code) {
  return code == 0x00ad || code == 0x034f || code == 0x061c || code == 0x115f || code == 0x1160 ||
         (code >= 0x180b && code <= 0x180f) || (code >= 0x200b && code <= 0x200f) ||
         (code >= 0x2028 && code <= 0x202e) || (code >= 0x2060 && code <= 0x206f) || code == 0x3164 ||
         (code >= 0xfe00 && code <= 0xfe0f) || code == 0xfeff || code == 0xffa0 || (code >= 0xfff9 && code <= 0xfffb) ||
         (code >= 0xe0000 && code <= 0xe007f) || (code >= 0xe0100 && code <= 0xe01ef);
}

// Code points Unicode reserves never to be characters (U+FFFE, U+FFFF and their
// like in every plane, U+FDD0..FDEF): not text.
bool IsNoncharacter(std::int32_t code) { return (code >= 0xfdd0 && code <= 0xfdef) || (code & 0xfffe) == 0xfffe; }

// The combining diacritical mark blocks (not every combining character of
// Unicode, which would need its tables): a mark with nothing before it to
// combine with lands on whatever is printed before the name.
bool IsCombiningMark(std::int32_t code) {
  return (code >= 0x0300 && code <= 0x036f) || (code >= 0x1ab0 && code <= 0x1aff) ||
         (code >= 0x1dc0 && code <= 0x1dff) || (code >= 0x20d0 && code <= 0x20ff) || (code >= 0xfe20 && code <= 0xfe2f);
}

bool IsSpace(std::int32_t code) {
  return code == 0x20 || code == 0xa0 || code == 0x1680 || (code >= 0x2000 && code <= 0x200a) || code == 0x202f ||
         code == 0x205f || code == 0x3000;
}

std::string CodeName(std::int32_t code) {
  char hex[16];
  std::snprintf(hex, sizeof hex, "U+%04X", static_cast<unsigned>(code));
  return hex;
}

}  // namespace

void CheckObjectName(std::string_view name, const std::string& field) {
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument(field + " \"" + EscapeName(name) + "\": " + why);
  };
  if (name.empty()) fail("an object needs a non-empty name");
  if (name.size() > kMaxObjectNameBytes) {
    fail(std::to_string(name.size()) + " bytes long, more than the limit of " + std::to_string(kMaxObjectNameBytes));
  }
  std::int32_t first = -1, last = -1;
  for (std::size_t at = 0; at < name.size();) {
    const std::size_t start = at;
    const std::int32_t code = NextCodePoint(name, &at);
    if (code < 0) fail("not valid UTF-8 at byte " + std::to_string(start));
    if (IsControl(code)) fail("control character " + CodeName(code) + " at byte " + std::to_string(start));
    if (IsInvisibleFormat(code)) {
      fail("invisible format character " + CodeName(code) + " at byte " + std::to_string(start));
    }
    if (IsNoncharacter(code)) fail("noncharacter " + CodeName(code) + " at byte " + std::to_string(start));
    if (first < 0 && IsCombiningMark(code)) fail("begins with the combining mark " + CodeName(code));
    if (first < 0) first = code;
    last = code;
  }
  if (IsSpace(first) || IsSpace(last)) fail("begins or ends with a space");
}

}  // namespace grasp::service
