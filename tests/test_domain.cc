#include "test_domain.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cstdlib>
#include <mutex>
#include <stdexcept>
#include <string>

namespace grasp::testing {

int ClaimTestDomain() {
  static std::mutex mutex;
  static int next = [] {
    if (const char* base = std::getenv("GRASPD_TEST_DOMAIN_BASE"); base != nullptr && *base != '\0') {
      const int b = std::atoi(base);
      if (b < 0 || b > kLastTestDomain) {
        throw std::runtime_error(std::string("GRASPD_TEST_DOMAIN_BASE must be in 0..230, got ") + base);
      }
      return b;
    }
    // Spread concurrent processes apart so that the first try usually succeeds.
    return kFirstTestDomain + static_cast<int>(getpid() % (kLastTestDomain - kFirstTestDomain + 1));
  }();
  std::lock_guard<std::mutex> lock(mutex);
  const int span = kLastTestDomain + 1;
  for (int attempt = 0; attempt < span; ++attempt) {
    const int domain = (next + attempt) % span;
    if (domain < kFirstTestDomain && std::getenv("GRASPD_TEST_DOMAIN_BASE") == nullptr) continue;
    const std::string lock_path = "/tmp/graspd-test-domain-" + std::to_string(domain) + ".lock";
    const int fd = open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0) continue;
    if (flock(fd, LOCK_EX | LOCK_NB) == 0) {
      next = domain + 1;  // the fd stays open, and the lock held, until this process exits
      return domain;
    }
    close(fd);
  }
  throw std::runtime_error("no free DDS test domain id: every lock /tmp/graspd-test-domain-*.lock is held");
}

}  // namespace grasp::testing
