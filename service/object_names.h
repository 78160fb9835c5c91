#pragma once
// The rule for catalogue names, which graspd publishes, logs and prints: text a
// person can read back and type, and that cannot forge log lines or drive a
// terminal.

#include <string>
#include <string_view>

#include "grasp/text_escape.h"  // EscapeName, EscapeControls

namespace grasp::service {

/// Longest catalogue name, bytes (graspd::MAX_NAME_LENGTH).
inline constexpr std::size_t kMaxObjectNameBytes = 128;

/// @throws std::invalid_argument "FIELD: ..." naming the fault and showing the
///         name escaped (EscapeName) unless `name` is 1 to kMaxObjectNameBytes
///         bytes of valid UTF-8 with no control character (U+0000-U+001F,
///         U+007F-U+009F), no invisible character (bidirectional overrides,
///         zero-width characters, line separators, BOM, tags, variation
///         selectors, Hangul fillers) and no noncharacter (U+FDD0-U+FDEF, U+FFFE
///         and U+FFFF in every plane), that does not begin with a combining
///         diacritical mark (U+0300-U+036F and the other blocks of them), nor
///         begin or end with a space (of any width).
void CheckObjectName(std::string_view name, const std::string& field = "name");

}  // namespace grasp::service
