// End-to-end closure search (sampling, classification, ranking) on the paper's
// two cases and on real meshes, one thread and all threads, next to the paper's
// 103 ms (cylinder) and 283 ms (sphere) for 10,000 sets; plus loading and
// sampling a generated 100,000-triangle mesh.
//
// The paper's cases:
//   cylinder: radius 0.3 m, height 1.0 m, mu 0.6, four fingers anywhere;
//   sphere:   radius 0.5 m, mu 0.4, thumb within 5 cm of the south pole, the other
//             three on the northern half (z > 0).
//
// usage: bench_plan [--sets N] [--repeat R]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "grasp/object_model.h"
#include "grasp/planner.h"

namespace {

using Clock = std::chrono::steady_clock;

grasp::FingerRegion Anywhere(const char* name) {
  grasp::FingerRegion region;
  region.finger = name;
  return region;
}

grasp::PlanRequest FourFingersAnywhere(double mu, std::int64_t sets) {
  grasp::PlanRequest request;
  request.mu = mu;
  request.max_sets = sets;
  request.fingers = {Anywhere("thumb"), Anywhere("index"), Anywhere("middle"), Anywhere("ring")};
  return request;
}

grasp::PlanRequest PaperSphere(std::int64_t sets) {
  grasp::PlanRequest request = FourFingersAnywhere(0.4, sets);
  request.fingers[0].shape = grasp::FingerRegion::Shape::kSphere;
  request.fingers[0].center_P = Eigen::Vector3d(0, 0, -0.5);
  request.fingers[0].radius = 0.05;
  for (int k = 1; k < 4; ++k) {
    grasp::FingerRegion& f = request.fingers[static_cast<std::size_t>(k)];
    f.shape = grasp::FingerRegion::Shape::kBox;
    f.box_min_P = Eigen::Vector3d(-1, -1, 0);
    f.box_max_P = Eigen::Vector3d(1, 1, 1);
  }
  return request;
}

struct Timed {
  grasp::PlanStats stats;  // of the fastest run
  double wall_ms{0};
  std::size_t grasps{0};
  double best_epsilon{0};
};

Timed Run(const grasp::ObjectModel& object, grasp::PlanRequest request, int threads, int repeat) {
  request.threads = threads;
  Timed best;
  best.wall_ms = 1e300;
  grasp::PlanScratch scratch;  // kept across runs, as a graspd worker keeps one
  for (int r = 0; r < repeat; ++r) {
    const Clock::time_point start = Clock::now();
    const grasp::PlanResult result = grasp::Plan(object, request, &scratch);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    if (ms < best.wall_ms) {
      best.wall_ms = ms;
      best.stats = result.stats;
      best.grasps = result.grasps.size();
      best.best_epsilon = result.grasps.empty() ? 0.0 : result.grasps.front().epsilon;
    }
  }
  return best;
}

void PrintRow(const char* name, const char* method, int threads, const Timed& t, const char* paper) {
  const grasp::PlanStats& s = t.stats;
  std::printf("| %s | %s | %d | %lld | %lld | %lld | %lld | %lld | %lld | %.2f | %.2f | %.2f | %.2f | %.4f | %s |\n",
              name, method, threads, static_cast<long long>(s.sets), static_cast<long long>(s.antipodal),
              static_cast<long long>(s.geometric), static_cast<long long>(s.force_closure),
              static_cast<long long>(s.unverified),
              static_cast<long long>(s.epsilons), s.sample_ms, s.classify_ms, s.rank_ms, s.total_ms,
              t.best_epsilon, paper);
}

// A closed UV sphere of about `triangles` triangles as binary STL.
std::filesystem::path WriteSphereStl(int triangles) {
  const int rings = static_cast<int>(std::sqrt(triangles / 2.0));
  const int segments = triangles / (2 * rings);
  const std::filesystem::path path = std::filesystem::temp_directory_path() / "bench_plan_sphere.stl";
  std::ofstream out(path, std::ios::binary);
  char header[80] = "bench_plan sphere";
  out.write(header, 80);
  std::vector<float> facets;
  auto vertex = [&](int i, int j) {
    const double theta = M_PI * i / rings, phi = 2 * M_PI * j / segments;
    return Eigen::Vector3f(static_cast<float>(0.1 * std::sin(theta) * std::cos(phi)),
                           static_cast<float>(0.1 * std::sin(theta) * std::sin(phi)),
                           static_cast<float>(0.1 * std::cos(theta)));
  };
  std::uint32_t count = 0;
  auto facet = [&](const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
    if ((b - a).cross(c - a).norm() == 0.0f) return;
    for (const Eigen::Vector3f* v : {&a, &a, &b, &c})  // normal slot (ignored) + 3 vertices
      for (int k = 0; k < 3; ++k) facets.push_back((*v)[k]);
    ++count;
  };
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      facet(vertex(i, j), vertex(i + 1, j), vertex(i + 1, j + 1));
      facet(vertex(i, j), vertex(i + 1, j + 1), vertex(i, j + 1));
    }
  }
  out.write(reinterpret_cast<const char*>(&count), 4);
  for (std::uint32_t f = 0; f < count; ++f) {
    out.write(reinterpret_cast<const char*>(&facets[f * 12]), 48);
    const std::uint16_t attributes = 0;
    out.write(reinterpret_cast<const char*>(&attributes), 2);
  }
  return path;
}

}  // namespace

int main(int argc, char** argv) {
  std::int64_t sets = 10000;
  int repeat = 5;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--sets")) sets = std::atoll(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--repeat")) repeat = std::atoi(argv[i + 1]);
    else { std::fprintf(stderr, "usage: %s [--sets N] [--repeat R]\n", argv[0]); return 2; }
  }
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::printf("bench_plan: %lld sets per plan, best of %d runs, top 10, seed 1, exact cones\n\n",
              static_cast<long long>(sets), repeat);

  const auto cylinder = grasp::ObjectModel::MakeCylinder(0.3, 1.0);
  const auto sphere = grasp::ObjectModel::MakeSphere(0.5);
  std::printf("| object | method | threads | sets | antipodal | geometric | force closure | unverified | "
              "epsilons | sample ms | classify ms | rank ms | total ms | best epsilon | paper |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  // "exact": the default, the exact test only on sets that could rank; "exact,
  // all classified": classify_all, every set tested (complete force-closure
  // counts, the same grasps).
  struct Variant {
    const char* name;
    grasp::Method method;
    bool classify_all;
  };
  for (int threads : {1, cores}) {
    for (const Variant v : {Variant{"exact", grasp::Method::kExact, false},
                            Variant{"exact, all classified", grasp::Method::kExact, true},
                            Variant{"geometric", grasp::Method::kGeometric, false}}) {
      grasp::PlanRequest c = FourFingersAnywhere(0.6, sets);
      c.method = v.method;
      c.classify_all = v.classify_all;
      PrintRow("cylinder d 0.6 h 1.0", v.name, threads, Run(*cylinder, c, threads, repeat), "103 ms");
      grasp::PlanRequest s = PaperSphere(sets);
      s.method = v.method;
      s.classify_all = v.classify_all;
      PrintRow("sphere r 0.5", v.name, threads, Run(*sphere, s, threads, repeat), "283 ms");
    }
    if (threads == cores && cores == 1) break;
  }
  for (const char* mesh : {"/usr/share/assimp/models/OBJ/WusonOBJ.obj", "/usr/share/assimp/models/STL/Spider_binary.stl"}) {
    if (!std::filesystem::exists(mesh)) continue;
    const auto object = grasp::ObjectModel::LoadMesh(mesh, grasp::LengthUnit::kMetre);
    const std::string name = std::filesystem::path(mesh).filename().string() + " (" +
                             std::to_string(object->report().triangles) + " triangles)";
    PrintRow(name.c_str(), "exact", 1, Run(*object, FourFingersAnywhere(0.5, sets), 1, repeat), "-");
  }

  // What a time budget buys: the same seed with budgets and no limit of sets,
  // against the fixed number of sets above without a budget (one thread, one
  // run each: a budget's outcome is the machine's speed, not a best of runs).
  std::printf("\n| object | time budget ms | sets drawn | epsilons | total ms | best epsilon | 5th epsilon |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const bool on_sphere : {false, true}) {
    const grasp::ObjectModel& object = on_sphere ? *sphere : *cylinder;
    for (const double budget_ms : {0.0, 30.0, 100.0, 300.0, 1000.0}) {
      grasp::PlanRequest request = on_sphere ? PaperSphere(sets) : FourFingersAnywhere(0.6, sets);
      request.top_k = 5;
      request.seed = 7;
      if (budget_ms > 0.0) {
        request.time_budget_ms = budget_ms;
        request.max_sets = std::int64_t{1} << 40;
      }
      grasp::PlanScratch scratch;
      const grasp::PlanResult result = grasp::Plan(object, request, &scratch);
      const auto epsilon = [&](std::size_t i) { return i < result.grasps.size() ? result.grasps[i].epsilon : 0.0; };
      std::printf("| %s | %s | %lld | %lld | %.1f | %.4f | %.4f |\n", on_sphere ? "sphere r 0.5" : "cylinder d 0.6 h 1.0",
                  budget_ms > 0.0 ? std::to_string(static_cast<int>(budget_ms)).c_str() : "none",
                  static_cast<long long>(result.stats.sets), static_cast<long long>(result.stats.epsilons),
                  result.stats.total_ms, epsilon(0), epsilon(4));
    }
  }

  const std::filesystem::path big = WriteSphereStl(100000);
  double best_load = 1e300;
  std::int64_t triangles = 0;
  for (int r = 0; r < repeat; ++r) {
    const Clock::time_point start = Clock::now();
    const auto object = grasp::ObjectModel::LoadMesh(big.string(), grasp::LengthUnit::kMetre);
    best_load = std::min(best_load, std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    triangles = object->report().triangles;
  }
  std::printf("\nload + 20,000 samples of a %lld-triangle binary STL: %.1f ms (best of %d; target < 1000 ms)\n",
              static_cast<long long>(triangles), best_load, repeat);
  std::filesystem::remove(big);
  return 0;
}
