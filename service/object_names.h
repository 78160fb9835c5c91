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

/// CheckReadableName with kMaxObjectNameBytes.
void CheckObjectName(std::string_view name, const std::string& field = "name");

}  // namespace grasp::service
