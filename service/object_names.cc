#include "object_names.h"

#include "grasp/text_escape.h"

namespace grasp::service {

void CheckObjectName(std::string_view name, const std::string& field) {
  CheckReadableName(name, kMaxObjectNameBytes, field);
}

}  // namespace grasp::service
