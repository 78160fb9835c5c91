// graspd: the grasp-planning service. See service_config.h for the options.
#include <malloc.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <ctime>
#include <exception>
#include <iostream>
#include <thread>

#include "grasp/dds_entities.h"
#include "graspd_service.h"
#include "log_line.h"
#include "service_config.h"

namespace {

// SIGINT and SIGTERM are blocked in every thread and taken by one thread with
// sigtimedwait, so the stop request runs in normal (not signal-handler) context.
class SignalWatcher {
 public:
  SignalWatcher() {
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set_, nullptr);  // before any thread exists: inherited
  }
  ~SignalWatcher() { Stop(); }
  // Joins the watching thread: before whatever its on_stop uses goes.
  void Stop() {
    done_ = true;
    if (thread_.joinable()) thread_.join();
  }
  template <typename OnStop>
  void Start(OnStop on_stop) {
    thread_ = std::thread([this, on_stop] {
      int signals = 0;
      const timespec poll{0, 100 * 1000 * 1000};
      while (!done_) {
        const int sig = sigtimedwait(&set_, nullptr, &poll);
        if (sig != SIGINT && sig != SIGTERM) continue;
        if (++signals == 1) {
          grasp::service::WriteLogLine(std::string(sig == SIGINT ? "SIGINT" : "SIGTERM") + ", shutting down");
          on_stop();
        } else {
          grasp::service::WriteLogLine("second signal, exiting at once");
          std::_Exit(128 + sig);  // the shell's convention for death by that signal
        }
      }
    });
  }

 private:
  sigset_t set_{};
  std::atomic<bool> done_{false};
  std::thread thread_;
};

}  // namespace

int main(int argc, char** argv) {
  // Keep freed memory in the process: each plan allocates and frees its
  // per-plan tables and result vectors (solver scratch, ~2 MB, was among them
  // before each worker kept its own), and glibc's default gives such blocks
  // back to the kernel, so every plan page-faulted them in afresh (measured
  // ~150 faults per 4,000-set plan, which made graspd's plans 1.5-3x slower
  // than the same plan in a benchmark's loop on a virtual machine). 32 MiB is the
  // largest mmap threshold every glibc accepts; the trim threshold is set only
  // if it is, since alone it would freeze the mmap threshold at 128 KiB. 64 MiB
  // per arena keeps a small plan's blocks (a few MB) while an idle graspd gives
  // back most of what plans of a million sets (~200 MB each) took.
  if (mallopt(M_MMAP_THRESHOLD, 32 << 20) == 0 || mallopt(M_TRIM_THRESHOLD, 64 << 20) == 0) {
    std::cerr << "graspd: warning: mallopt refused; plans may page-fault their scratch in afresh\n";
  }
  using grasp::service::GraspdConfig;
  GraspdConfig config;
  try {
    config = grasp::service::ParseGraspdArgs(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const std::exception& e) {
    std::cerr << "graspd: " << e.what() << "\n" << grasp::service::GraspdUsage();
    return 2;
  }
  if (config.help) {
    std::cout << grasp::service::GraspdUsage();
    return 0;
  }
  try {
    // Before any thread or DDS entity: never run on Cyclone's multicast default.
    const std::string uri = grasp::dds::EnsureDdsConfig();
    std::cerr << "graspd: DDS configuration " << uri << "\n";
  } catch (const std::exception& e) {
    std::cerr << "graspd: " << e.what() << "\n";
    return 1;
  }
  try {
    // Mesh loads on request need the parser; say so now rather than at the first upload.
    const std::string parser = grasp::service::FindMeshParser(config.service.mesh_sandbox);
    if (::access(parser.c_str(), X_OK) != 0) {
      std::cerr << "graspd: warning: mesh parser '" << parser
                << "' is not executable: mesh loads will fail (set GRASPD_MESH_PARSER)\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "graspd: warning: " << e.what() << "\n";
  }
  SignalWatcher signals;
  try {
    grasp::service::Service service(config.service);
    // A signal during start-up (a large models folder takes a while) stops the
    // loads too, rather than waiting for them.
    std::atomic<bool> stopping{false};
    signals.Start([&service, &stopping] {
      stopping = true;
      service.RequestStop();
    });
    struct StopWatching {
      SignalWatcher* signals;
      ~StopWatching() { signals->Stop(); }  // before `service` and `stopping` go
    } stop_watching{&signals};
    grasp::service::LoadStartupObjects(config, service, &stopping);
    if (stopping) {
      std::cerr << "graspd: stopped during start-up\n";
      return 0;
    }
    service.Run();
  } catch (const std::invalid_argument& e) {
    std::cerr << "graspd: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "graspd: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
