#pragma once
// The rule for catalogue names, which graspd publishes, logs and prints: text a
// person can read back and type, and that cannot forge log lines or drive a
// terminal.

#include <string>
#include <string_view>

namespace grasp::service {

/// Longest catalogue name, bytes (graspd::MAX_NAME_LENGTH).
inline constexpr std::size_t kMaxObjectNameBytes = 128;

/// @throws std::invalid_argument "FIELD: ..." naming the fault and showing the
///         name escaped (EscapeName) unless `name` is 1 to kMaxObjectNameBytes
///         bytes of valid UTF-8 with no control character (U+0000-U+001F,
///         U+007F-U+009F) and no invisible format character (bidirectional
///         overrides, zero-width characters, line separators, BOM), that neither
///         begins nor ends with a space (of any width).
void CheckObjectName(std::string_view name, const std::string& field = "name");

/// `text` safe to log or print: control characters (C0, DEL, C1) and bytes that
/// are not valid UTF-8 written as \xNN (per byte), other text as it is.
std::string EscapeControls(std::string_view text);

/// A name for an error message: EscapeControls of at most its first `max_bytes`
/// (then "..."), with '"' and '\' escaped too, so that it can be shown in quotes.
std::string EscapeName(std::string_view name, std::size_t max_bytes = 64);

}  // namespace grasp::service
