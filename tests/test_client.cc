#include "test_client.h"

#include <algorithm>
#include <thread>

namespace grasp::testing {

bool WaitForStatus(Client& client, const std::function<bool(const ServiceInfo&)>& done,
                   std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    for (const ServiceInfo& s : client.Services(std::chrono::milliseconds(200))) {
      if (done(s)) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

std::vector<ObjectInfo> WaitForObjects(Client& client, const std::vector<std::string>& names,
                                       std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    std::vector<ObjectInfo> objects = client.Objects(std::chrono::milliseconds(500));
    const bool all = std::all_of(names.begin(), names.end(), [&](const std::string& n) {
      return std::any_of(objects.begin(), objects.end(), [&](const ObjectInfo& o) { return o.report.name == n; });
    });
    if (all || std::chrono::steady_clock::now() >= deadline) return objects;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

}  // namespace grasp::testing
