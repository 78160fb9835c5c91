#pragma once
// Text from elsewhere (object names, file paths, a service's messages) made safe
// to log or print on a terminal: nothing in it can forge a line, send escape
// codes or reorder what is shown. And the rule for names people read back and
// type (objects, fingers).

#include <cstddef>
#include <string>
#include <string_view>

namespace grasp {

/// `text` safe to log or print: control characters (C0, DEL, C1) and bytes that
/// are not valid UTF-8 written as \xNN (per byte), invisible characters
/// (bidirectional overrides, zero-width spaces, line separators, ...; not the
/// joiners and variation selectors that scripts and emoji need) and
/// noncharacters as \u{XXXX}, other text as it is.
std::string EscapeControls(std::string_view text);

/// @throws std::invalid_argument "FIELD \"NAME\": why" (the name escaped) unless
///         `name` is 1 to `max_bytes` bytes of valid UTF-8 with no control
///         character (U+0000-U+001F, U+007F-U+009F), no invisible character
///         (bidirectional overrides, zero-width characters, line separators, BOM,
///         tags, variation selectors, Hangul fillers; but a zero-width joiner or
///         non-joiner between two characters and a text/emoji variation selector
///         after one, as Persian, Indic scripts and emoji need) and no noncharacter
///         (U+FDD0-U+FDEF, U+FFFE and U+FFFF in every plane), that does not begin
///         with a combining diacritical mark (U+0300-U+036F and the other blocks
///         of them), nor begin or end with a space (of any width).
void CheckReadableName(std::string_view name, std::size_t max_bytes, const std::string& field);

/// Text to show in quotes in a message: EscapeControls of at most its first
/// `max_bytes` (then "..."), with '"' and '\' escaped too.
std::string EscapeName(std::string_view name, std::size_t max_bytes = 64);

}  // namespace grasp
