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
///         U+007F-U+009F) that neither begins nor ends with a space.
void CheckObjectName(std::string_view name, const std::string& field = "name");

/// `name` with every byte outside printable ASCII, and '"' and '\', written as
/// \xNN (so also a name's UTF-8 letters: the form is for error messages only),
/// at most `max_bytes` of it followed by "..." when longer.
std::string EscapeName(std::string_view name, std::size_t max_bytes = 64);

}  // namespace grasp::service
