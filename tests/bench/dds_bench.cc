// bench_dds: what DDS adds to planning. Starts its own graspd child (the paper's
// cylinder) on a private domain over loopback, then measures
//  - request-to-reply latency (p50, p99) of one client, next to the in-process
//    time of the same grasp::Plan call (same object, same request, one thread,
//    as each graspd worker plans), for a small request (1,000 sets) and a
//    one-set request (almost pure round-trip cost);
//  - throughput with 1, 2, 4 and 8 concurrent clients (each with one request in
//    flight at a time), next to the same number of in-process threads running
//    the same plans.
// Prints markdown tables.
//
//   bench_dds [--requests N] [--sets N] [--domain ID] [--graspd PATH] [--latency-only]
// CYCLONEDDS_URI, when unset, is set to the project's loopback configuration.
#include <fcntl.h>
#include <malloc.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "test_domain.h"
#include "grasp/client.h"
#include "grasp/object_model.h"
#include "grasp/planner.h"

extern char** environ;

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr const char* kCylinderSpec = "cylinder:radius=0.3,height=1.0";
constexpr milliseconds kCallTimeout{120000};

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> values, double p) {
  std::sort(values.begin(), values.end());
  const std::size_t i = static_cast<std::size_t>(p * static_cast<double>(values.size() - 1) + 0.5);
  return values[std::min(i, values.size() - 1)];
}


/// graspd as a child that dies with this process and is stopped on destruction.
class Graspd {
 public:
  Graspd(int domain, const std::string& path) {
    std::vector<std::string> argv{path, "--domain", std::to_string(domain), "--object",
                                  std::string("cylinder=") + kCylinderSpec};
    std::vector<char*> c_argv;
    for (std::string& a : argv) c_argv.push_back(a.data());
    c_argv.push_back(nullptr);
    const pid_t parent = getpid();
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (getppid() != parent) _exit(127);
      const int null_fd = open("/dev/null", O_WRONLY);
      if (null_fd >= 0) dup2(null_fd, STDOUT_FILENO);  // keep graspd's stderr for failures
      execve(c_argv[0], c_argv.data(), environ);
      _exit(127);
    }
  }
  ~Graspd() {
    kill(pid_, SIGTERM);
    int status = 0;
    for (int i = 0; i < 500 && waitpid(pid_, &status, WNOHANG) == 0; ++i) {
      std::this_thread::sleep_for(milliseconds(10));
    }
    if (waitpid(pid_, &status, WNOHANG) == 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status, 0);
    }
  }
  Graspd(const Graspd&) = delete;
  Graspd& operator=(const Graspd&) = delete;

 private:
  pid_t pid_{-1};
};

grasp::PlanCall MakeCall(std::int64_t sets, std::uint64_t seed, int top_k = 10) {
  grasp::PlanCall call;
  call.object = "cylinder";
  call.request.fingers = grasp::MakeUnconstrainedFingers(4);
  call.request.mu = 0.5;
  call.request.max_sets = sets;
  call.request.top_k = top_k;
  call.request.seed = seed;
  call.request.threads = 1;  // as a graspd worker plans
  return call;
}

grasp::PlanReply CheckedPlan(grasp::Client& client, const grasp::PlanCall& call) {
  grasp::PlanReply reply = client.Plan(call, kCallTimeout);
  if (reply.status != grasp::ReplyStatus::kOk) {
    throw std::runtime_error("graspd answered " + std::string(grasp::ToString(reply.status)) + ": " + reply.message);
  }
  return reply;
}

struct Latency {
  double in_process_p50, dds_p50, dds_p99, service_p50, queue_p50;
  double transport_p50;  ///< round trip minus graspd's receipt-to-reply, per request
  double overhead_p50;   ///< round trip minus graspd's planning time (PlanStats::total_ms), per request
};

Latency MeasureLatency(grasp::Client& client, const grasp::ObjectModel& object, std::int64_t sets, int top_k,
                       int requests, std::size_t* grasps) {
  std::vector<double> local, remote, service, queue, transport, overhead;
  grasp::PlanScratch scratch;  // kept across plans, as each graspd worker keeps one
  for (int i = 0; i < requests; ++i) {
    // The same seed each time: the same work, so the spread is the transport's.
    const grasp::PlanCall call = MakeCall(sets, 1, top_k);
    Clock::time_point t0 = Clock::now();
    const grasp::PlanResult result = grasp::Plan(object, call.request, &scratch);
    local.push_back(Ms(Clock::now() - t0));
    t0 = Clock::now();
    const grasp::PlanReply reply = CheckedPlan(client, call);
    remote.push_back(Ms(Clock::now() - t0));
    service.push_back(reply.service_ms);
    transport.push_back(remote.back() - reply.service_ms);
    overhead.push_back(remote.back() - reply.result.stats.total_ms);
    queue.push_back(reply.queue_ms);
    if (reply.result.grasps.size() != result.grasps.size()) {
      throw std::runtime_error("graspd and the in-process planner disagree on the number of grasps");
    }
    *grasps = reply.result.grasps.size();
  }
  return {Percentile(local, 0.5), Percentile(remote, 0.5), Percentile(remote, 0.99), Percentile(service, 0.5),
          Percentile(queue, 0.5), Percentile(transport, 0.5), Percentile(overhead, 0.5)};
}

/// Requests per second with `clients` clients each sending `per_client` requests
/// one after the other.
double MeasureDdsThroughput(int domain, int clients, int per_client, std::int64_t sets) {
  std::vector<std::unique_ptr<grasp::Client>> pool;
  for (int c = 0; c < clients; ++c) {
    grasp::ClientOptions options;
    options.domain_id = domain;
    options.retry_interval = std::chrono::seconds(600);  // a retry would plan twice and skew the figure
    pool.push_back(std::make_unique<grasp::Client>(options));
    if (!pool.back()->WaitForService(milliseconds(30000))) throw std::runtime_error("graspd did not match");
    CheckedPlan(*pool.back(), MakeCall(1, 1));  // warm: discovery done, first reply matched
  }
  std::atomic<bool> failed{false};
  std::vector<std::thread> threads;
  const Clock::time_point t0 = Clock::now();
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      try {
        for (int i = 0; i < per_client; ++i) {
          CheckedPlan(*pool[static_cast<std::size_t>(c)],
                      MakeCall(sets, static_cast<std::uint64_t>(1 + i + per_client * c)));
        }
      } catch (const std::exception& e) {
        std::cerr << "client " << c << ": " << e.what() << "\n";
        failed = true;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const double seconds = Ms(Clock::now() - t0) / 1000.0;
  if (failed) throw std::runtime_error("a throughput client failed");
  return clients * per_client / seconds;
}

double MeasureLocalThroughput(const grasp::ObjectModel& object, int threads_count, int per_thread,
                              std::int64_t sets) {
  std::vector<std::thread> threads;
  const Clock::time_point t0 = Clock::now();
  for (int c = 0; c < threads_count; ++c) {
    threads.emplace_back([&, c] {
      grasp::PlanScratch scratch;
      for (int i = 0; i < per_thread; ++i) {
        grasp::Plan(object, MakeCall(sets, static_cast<std::uint64_t>(1 + i + per_thread * c)).request, &scratch);
      }
    });
  }
  for (std::thread& t : threads) t.join();
  return threads_count * per_thread / (Ms(Clock::now() - t0) / 1000.0);
}

int ArgInt(int argc, char** argv, const char* name, int fallback) {
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], name) == 0) return std::atoi(argv[i + 1]);
  }
  return fallback;
}

}  // namespace

int main(int argc, char** argv) {
  // The in-process side keeps freed memory as graspd does (see graspd_main.cc),
  // so that both plan without page-faulting their scratch in afresh.
  if (mallopt(M_MMAP_THRESHOLD, 32 << 20) != 0) mallopt(M_TRIM_THRESHOLD, 64 << 20);
  try {
    for (int i = 1; i < argc; ++i) {
      if (std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0) {
        std::cout << "usage: bench_dds [--requests N (30)] [--sets N (1000)] [--domain ID] [--graspd PATH]\n"
                     "                 [--latency-only]\n";
        return 0;
      }
    }
    const int requests = std::max(2, ArgInt(argc, argv, "--requests", 30));
    bool latency_only = false;
    for (int i = 1; i < argc; ++i) latency_only = latency_only || std::strcmp(argv[i], "--latency-only") == 0;
    std::string graspd_path = GRASPD_BIN;
    for (int i = 1; i + 1 < argc; ++i) {
      if (std::strcmp(argv[i], "--graspd") == 0) graspd_path = argv[i + 1];
    }
    const std::int64_t sets = std::max(1, ArgInt(argc, argv, "--sets", 1000));
    const int domain = ArgInt(argc, argv, "--domain", -1) >= 0 ? ArgInt(argc, argv, "--domain", -1) : grasp::testing::ClaimTestDomain();
    if (std::getenv("CYCLONEDDS_URI") == nullptr) {
      const std::string uri = std::string("file://") + GRASPD_SOURCE_DIR + "/deploy/cyclonedds-loopback.xml";
      setenv("CYCLONEDDS_URI", uri.c_str(), 1);  // before any DDS entity and before graspd starts
    }

    const Graspd graspd(domain, graspd_path);
    grasp::ClientOptions options;
    options.domain_id = domain;
    options.retry_interval = std::chrono::seconds(600);
    grasp::Client client(options);
    if (!client.WaitForService(milliseconds(30000))) throw std::runtime_error("graspd did not start");
    const std::vector<grasp::ServiceInfo> services = client.Services(milliseconds(10000));
    const int workers = services.empty() ? 0 : services.front().workers;
    int samples = 20000;
    for (const grasp::ObjectInfo& info : client.Objects(milliseconds(10000))) {
      if (info.report.name == "cylinder") samples = info.sample_count;
    }
    // The service's object, rebuilt in process (graspd samples with seed 1).
    const std::shared_ptr<const grasp::ObjectModel> object =
        grasp::ObjectModel::FromSpec(kCylinderSpec, grasp::SamplingOptions{samples, 1});
    CheckedPlan(client, MakeCall(1, 1));  // warm-up: discovery and the first reply's matching

    std::printf("# bench_dds: graspd over DDS (loopback, domain %d, %s) vs in-process grasp::Plan\n\n", domain,
                std::getenv("CYCLONEDDS_URI"));
    std::printf("cylinder r=0.3 h=1.0, %d samples, 4 fingers anywhere, mu 0.5, exact method, top 10; graspd has %d "
                "workers, %u hardware threads\n\n",
                samples, workers, std::thread::hardware_concurrency());

    std::printf("## Latency, one client, %d sequential requests each (p99 of %d samples is near the maximum)\n\n",
                requests, requests);
    std::printf("| request | grasps in reply | in-process Plan p50 (ms) | DDS round trip p50 (ms) | p99 (ms) | "
                "graspd receipt-to-reply p50 (ms) | queue p50 (ms) | transport p50 (ms) | DDS - in-process p50 (ms) | "
                "DDS overhead, paired, p50 (ms) |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    struct Row {
      std::int64_t sets;
      int top_k;
    };
    // One set: almost pure round trip. Top 1 vs 10: what the reply's size costs.
    // Four times the sets, top 1: the same reply after a longer plan (how long
    // the waiting threads sit idle).
    for (const Row row : {Row{1, 10}, Row{sets, 1}, Row{sets, 10}, Row{4 * sets, 1}}) {
      std::size_t grasps = 0;
      const Latency l = MeasureLatency(client, *object, row.sets, row.top_k, requests, &grasps);
      std::printf("| %lld set%s, top %d | %zu | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.3f |\n",
                  static_cast<long long>(row.sets), row.sets == 1 ? "" : "s", row.top_k, grasps, l.in_process_p50,
                  l.dds_p50, l.dds_p99, l.service_p50, l.queue_p50, l.transport_p50, l.dds_p50 - l.in_process_p50,
                  l.overhead_p50);
    }
    std::printf("\nDDS overhead, paired: each request's round trip minus graspd's own planning time of that\n"
                "request (PlanStats::total_ms), so load changes between the in-process and DDS runs cancel.\n");
    if (latency_only) return 0;

    const int total = std::max(8, requests / 2 * 2);
    std::printf("\n## Throughput, %lld sets per request, %d requests per row, one in flight per client\n\n",
                static_cast<long long>(sets), total);
    std::printf("| clients | DDS (requests/s) | in-process, same number of threads (plans/s) | DDS / in-process |\n");
    std::printf("|---:|---:|---:|---:|\n");
    for (const int clients : {1, 2, 4, 8}) {
      const int per_client = std::max(1, total / clients);
      // In-process first: measured right after a DDS row, it came out 25 % slower
      // than graspd for the same seeds (1 client: 124-132 plans/s against 166 when
      // run first); the cause was not found.
      const double local = MeasureLocalThroughput(*object, clients, per_client, sets);
      const double dds = MeasureDdsThroughput(domain, clients, per_client, sets);
      std::printf("| %d | %.2f | %.2f | %.2f |\n", clients, dds, local, dds / local);
    }
    std::printf("\nTransport: the client's round trip minus graspd's own receipt-to-reply time (DDS both ways,\n"
                "the client's routing). In-process threads beyond the cores share them, as graspd's %d workers do.\n",
                workers);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench_dds: " << e.what() << "\n";
    return 1;
  }
}
