#pragma once
// Waiting on graspd's published state through grasp::Client, for the tests that
// run a service (in process or as a child) and for the benchmarks.

#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include "grasp/client.h"

namespace grasp::testing {

/// Polls `client`'s view of graspd's status until `done` holds for some service
/// (the status is republished periodically). @returns false at `timeout`.
bool WaitForStatus(Client& client, const std::function<bool(const ServiceInfo&)>& done,
                   std::chrono::milliseconds timeout);

/// The catalogue once it holds every one of `names` (graspd publishes its start-up
/// objects one by one, possibly after a client has matched); what is there on timeout.
std::vector<ObjectInfo> WaitForObjects(Client& client, const std::vector<std::string>& names,
                                       std::chrono::milliseconds timeout);

}  // namespace grasp::testing
