#pragma once
// Text from elsewhere (object names, file paths, a service's messages) made safe
// to log or print on a terminal: nothing in it can forge a line or send escape
// codes.

#include <cstdint>
#include <string>
#include <string_view>

namespace grasp {

/// `text` safe to log or print: control characters (C0, DEL, C1) and bytes that
/// are not valid UTF-8 written as \xNN (per byte), other text as it is.
std::string EscapeControls(std::string_view text);

/// Text to show in quotes in a message: EscapeControls of at most its first
/// `max_bytes` (then "..."), with '"' and '\' escaped too.
std::string EscapeName(std::string_view name, std::size_t max_bytes = 64);

namespace internal {

/// The code point starting at text[*at] (advancing *at past it), or -1 for a
/// byte that does not start a valid UTF-8 sequence (overlong forms and
/// surrogates included; *at is then unchanged). Precondition: *at < text.size().
std::int32_t NextCodePoint(std::string_view text, std::size_t* at);

/// C0, DEL and C1 control characters.
bool IsControl(std::int32_t code);

}  // namespace internal
}  // namespace grasp
