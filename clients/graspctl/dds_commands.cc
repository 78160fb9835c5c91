// Online verbs (objects, load, unload, status) go over DDS through grasp::Client.
// Until the client library lands they report that they are unavailable.
#include <iostream>

#include "commands.h"

namespace graspctl {
namespace {
int Unavailable(const char* verb) {
  std::cerr << "graspctl " << verb << ": the DDS client is not built into this graspctl\n";
  return 1;
}
}  // namespace

int RunObjects(Args) { return Unavailable("objects"); }
int RunLoad(Args) { return Unavailable("load"); }
int RunUnload(Args) { return Unavailable("unload"); }
int RunStatus(Args) { return Unavailable("status"); }

}  // namespace graspctl
