#include "grasp/text_escape.h"

#include <cstdint>
#include <cstdio>
#include <stdexcept>

namespace grasp {
namespace {

// The code point starting at text[*at] (advancing *at past it), or -1 for a
// byte that does not start a valid UTF-8 sequence (overlong forms and
// surrogates included; *at is then unchanged). Precondition: *at < text.size().
std::int32_t NextCodePoint(std::string_view text, std::size_t* at) {
  const auto byte = [&](std::size_t i) { return static_cast<std::uint8_t>(text[i]); };
  const std::uint8_t lead = byte(*at);
  int length = 0;
  std::int32_t code = 0;
  std::int32_t min = 0;
  if (lead < 0x80) {
    ++*at;
    return lead;
  } else if ((lead & 0xe0) == 0xc0) {
    length = 2, code = lead & 0x1f, min = 0x80;
  } else if ((lead & 0xf0) == 0xe0) {
    length = 3, code = lead & 0x0f, min = 0x800;
  } else if ((lead & 0xf8) == 0xf0) {
    length = 4, code = lead & 0x07, min = 0x10000;
  } else {
    return -1;
  }
  if (*at + static_cast<std::size_t>(length) > text.size()) return -1;
  for (int k = 1; k < length; ++k) {
    const std::uint8_t next = byte(*at + static_cast<std::size_t>(k));
    if ((next & 0xc0) != 0x80) return -1;
    code = (code << 6) | (next & 0x3f);
  }
  if (code < min || code > 0x10ffff || (code >= 0xd800 && code <= 0xdfff)) return -1;
  *at += static_cast<std::size_t>(length);
  return code;
}

// C0, DEL and C1 control characters.
bool IsControl(std::int32_t code) { return code < 0x20 || (code >= 0x7f && code <= 0x9f); }

// Invisible characters that change how text around them looks (Unicode's format
// characters and separators): two names that differ only in them look alike.
// So are tags (U+E0000..E007F), variation selectors, the combining grapheme
// joiner U+034F, the Mongolian free variation selectors and the Hangul fillers.
bool IsInvisible(std::int32_t code) {
  return code == 0x00ad || code == 0x034f || code == 0x061c || code == 0x115f || code == 0x1160 ||
         (code >= 0x180b && code <= 0x180f) || (code >= 0x200b && code <= 0x200f) ||
         (code >= 0x2028 && code <= 0x202e) || (code >= 0x2060 && code <= 0x206f) || code == 0x3164 ||
         (code >= 0xfe00 && code <= 0xfe0f) || code == 0xfeff || code == 0xffa0 || (code >= 0xfff9 && code <= 0xfffb) ||
         (code >= 0xe0000 && code <= 0xe007f) || (code >= 0xe0100 && code <= 0xe01ef);
}

// Zero-width (non-)joiners and the text/emoji variation selectors: invisible,
// but ordinary Persian and Indic spelling and emoji need them, and they neither
// reorder nor break a line. Names may hold them after a visible character.
bool IsJoinerOrSelector(std::int32_t code) {
  return code == 0x200c || code == 0x200d || code == 0xfe0e || code == 0xfe0f;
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

void AppendHex(std::string_view bytes, std::string* out) {
  for (const char c : bytes) {
    char hex[5];
    std::snprintf(hex, sizeof hex, "\\x%02x", static_cast<unsigned char>(c));
    *out += hex;
  }
}

std::string Escape(std::string_view text, bool quotes) {
  std::string out;
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t start = at;
    const std::int32_t code = NextCodePoint(text, &at);
    if (code < 0) {
      at = start + 1;  // one bad byte
      AppendHex(text.substr(start, 1), &out);
    } else if (IsControl(code) || (quotes && (code == '"' || code == '\\'))) {
      AppendHex(text.substr(start, at - start), &out);
    } else if ((IsInvisible(code) && !IsJoinerOrSelector(code)) || IsNoncharacter(code)) {
      char escaped[16];
      std::snprintf(escaped, sizeof escaped, "\\u{%04X}", static_cast<unsigned>(code));
      out += escaped;
    } else {
      out += text.substr(start, at - start);
    }
  }
  return out;
}

}  // namespace

std::string EscapeControls(std::string_view text) { return Escape(text, false); }

std::string EscapeName(std::string_view name, std::size_t max_bytes) {
  if (name.size() <= max_bytes) return Escape(name, true);
  return Escape(name.substr(0, max_bytes), true) + "...";
}

void CheckReadableName(std::string_view name, std::size_t max_bytes, const std::string& field) {
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument(field + " \"" + EscapeName(name) + "\": " + why);
  };
  if (name.empty()) fail("a name must not be empty");
  if (name.size() > max_bytes) {
    fail(std::to_string(name.size()) + " bytes long, more than the limit of " + std::to_string(max_bytes));
  }
  std::int32_t first = -1, last = -1;
  for (std::size_t at = 0; at < name.size();) {
    const std::size_t start = at;
    const std::int32_t code = NextCodePoint(name, &at);
    if (code < 0) fail("not valid UTF-8 at byte " + std::to_string(start));
    if (IsControl(code)) fail("control character " + CodeName(code) + " at byte " + std::to_string(start));
    // A joiner between two characters, a selector after one (a joiner may follow
    // a selector, as in emoji sequences); anywhere else they only hide.
    const bool joins = (code == 0x200c || code == 0x200d) && last >= 0 && !IsSpace(last) && at < name.size();
    const bool selects = (code == 0xfe0e || code == 0xfe0f) && last >= 0 && !IsSpace(last) && !IsJoinerOrSelector(last);
    if (IsInvisible(code) && !joins && !selects) {
      fail("invisible format character " + CodeName(code) + " at byte " + std::to_string(start));
    }
    if (IsNoncharacter(code)) fail("noncharacter " + CodeName(code) + " at byte " + std::to_string(start));
    if (first < 0 && IsCombiningMark(code)) fail("begins with the combining mark " + CodeName(code));
    if (first < 0) first = code;
    last = code;
  }
  if (IsSpace(first) || IsSpace(last)) fail("begins or ends with a space");
}

}  // namespace grasp
