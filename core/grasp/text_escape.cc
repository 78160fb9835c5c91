#include "grasp/text_escape.h"

#include <cstdio>

namespace grasp {
namespace internal {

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

bool IsControl(std::int32_t code) { return code < 0x20 || (code >= 0x7f && code <= 0x9f); }

}  // namespace internal

namespace {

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
    const std::int32_t code = internal::NextCodePoint(text, &at);
    if (code < 0) {
      at = start + 1;  // one bad byte
      AppendHex(text.substr(start, 1), &out);
    } else if (internal::IsControl(code) || (quotes && (code == '"' || code == '\\'))) {
      AppendHex(text.substr(start, at - start), &out);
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

}  // namespace grasp
