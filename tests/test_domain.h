#pragma once
// DDS domain ids for tests and benchmarks, so that concurrent runs on one
// machine (ctest -j, two checkouts, a benchmark next to the suite) never share one.

namespace grasp::testing {

inline constexpr int kFirstTestDomain = 20;
inline constexpr int kLastTestDomain = 230;

/// A DDS domain id no other test process on this machine holds: ids are claimed by
/// an exclusive lock on /tmp/graspd-test-domain-ID.lock, kept until this process
/// exits. The search starts at GRASPD_TEST_DOMAIN_BASE when set (0..230), else at a
/// value derived from the process id, and each call claims a new id. Thread-safe.
/// @throws std::runtime_error when every id of kFirstTestDomain..230 is taken, or
/// GRASPD_TEST_DOMAIN_BASE is out of range.
int ClaimTestDomain();

}  // namespace grasp::testing
