// Force-closure classification on the paper's two setups (Liu, Jiang & Cheng
// 2024, Table 1), every method on the same 10,000 contact sets in the same run:
//   cylinder: diameter 0.6 m, height 1.0 m, mu 0.6, four contacts uniform by area;
//   sphere:   radius 0.5 m, mu 0.4, thumb fixed at the south pole, the other three
//             uniform on the opposite (northern) half.
// Prints one table per setup: sets, antipodal, geometric yes, exact yes, false yes
// (against the exact-cone verdict), ns per set, and ms per 10,000 sets next to the
// paper's 103 ms / 283 ms. Single-threaded throughout.
//
// usage: bench_force_closure [--sets N] [--repeat R] [--seed S]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <libqhull_r/qhull_ra.h>

#include "grasp/contact.h"
#include "grasp/force_closure.h"
#include "grasp/geometric_test.h"
#include "grasp/object_model.h"

namespace {

using grasp::Contact;
using grasp::Grasp;
using Clock = std::chrono::steady_clock;

// splitmix64: a fixed, portable generator so the sets are the same everywhere.
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t Next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  std::size_t Below(std::size_t n) { return static_cast<std::size_t>(Next() % n); }
};

Contact FromSample(const grasp::SurfaceSample& s, double mu) {
  return grasp::MakeContact(s.p_OS, s.n_O, mu);
}

std::vector<Grasp> CylinderSets(int count, std::uint64_t seed) {
  constexpr double kMu = 0.6;
  const auto cylinder = grasp::ObjectModel::MakeCylinder(0.3, 1.0, {50000, seed});
  const std::vector<grasp::SurfaceSample>& samples = cylinder->samples();
  SplitMix64 rng{seed};
  std::vector<Grasp> sets;
  sets.reserve(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    std::array<Contact, 4> c;
    for (Contact& contact : c) contact = FromSample(samples[rng.Below(samples.size())], kMu);
    sets.emplace_back(c);
  }
  return sets;
}

std::vector<Grasp> SphereSets(int count, std::uint64_t seed) {
  constexpr double kMu = 0.4;
  constexpr double kRadius = 0.5;
  const auto sphere = grasp::ObjectModel::MakeSphere(kRadius, {50000, seed});
  std::vector<grasp::SurfaceSample> north;
  for (const grasp::SurfaceSample& s : sphere->samples()) {
    if (s.p_OS.z() > 0.0) north.push_back(s);
  }
  const Contact thumb =
      grasp::MakeContact(Eigen::Vector3d(0, 0, -kRadius), Eigen::Vector3d::UnitZ(), kMu);
  SplitMix64 rng{seed};
  std::vector<Grasp> sets;
  sets.reserve(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    std::array<Contact, 4> c;
    c[0] = thumb;
    for (int k = 1; k < 4; ++k) c[static_cast<std::size_t>(k)] = FromSample(north[rng.Below(north.size())], kMu);
    sets.emplace_back(c);
  }
  return sets;
}

// GraspIt!-style hull test: Qhull's hull of the linearised primitive wrenches
// (unit edge forces, torques / L); force closure iff every facet has the origin
// strictly inside. Qhull is rebuilt per set, which is what such planners do.
class QhullTest {
 public:
  explicit QhullTest(int edges) : edges_(edges) { errfile_ = std::fopen("/dev/null", "w"); }
  ~QhullTest() { std::fclose(errfile_); }

  bool IsForceClosure(const Grasp& g, double length) {
    points_.clear();
    for (const Contact& c : g.contacts()) {
      const double theta = std::atan(c.mu);
      Eigen::Vector3d e1 = c.n_O.unitOrthogonal();
      Eigen::Vector3d e2 = c.n_O.cross(e1);
      for (int k = 0; k < edges_; ++k) {
        const double phi = 2.0 * M_PI * k / edges_;
        const Eigen::Vector3d f = std::cos(theta) * c.n_O +
                                  std::sin(theta) * (std::cos(phi) * e1 + std::sin(phi) * e2);
        const Eigen::Vector3d tau = c.p_OC.cross(f) / length;
        for (int d = 0; d < 3; ++d) points_.push_back(f[d]);
        for (int d = 0; d < 3; ++d) points_.push_back(tau[d]);
      }
    }
    qhT qh_qh;
    qhT* qh = &qh_qh;
    qh_zero(qh, errfile_);
    char options[] = "qhull Qt";
    const int exitcode = qh_new_qhull(qh, 6, static_cast<int>(points_.size() / 6), points_.data(),
                                      False, options, nullptr, errfile_);
    bool inside = exitcode == 0;
    if (inside) {
      facetT* facet;
      FORALLfacets {
        // Inside means normal . 0 + offset < 0.
        if (facet->offset >= -kMargin) {
          inside = false;
          break;
        }
      }
    }
    qh_freeqhull(qh, !qh_ALL);
    int curlong, totlong;
    qh_memfreeshort(qh, &curlong, &totlong);
    return inside;
  }

 private:
  static constexpr double kMargin = 1e-12;
  int edges_;
  std::FILE* errfile_;
  std::vector<double> points_;
};

double LargestRadius(const std::vector<Grasp>& sets) {
  double r = 0;
  for (const Grasp& g : sets)
    for (const Contact& c : g.contacts()) r = std::max(r, c.p_OC.norm());
  return r;
}

struct Row {
  std::string method;
  long antipodal = -1;
  long yes = 0;
  long false_yes = -1;
  double ns_per_set = 0;
};

// Times `classify` over all sets `repeat` times; keeps the fastest run.
Row Measure(const std::string& name, const std::vector<Grasp>& sets, int repeat,
            const std::vector<char>* reference, const std::function<bool(const Grasp&)>& classify) {
  Row row;
  row.method = name;
  std::vector<char> verdicts(sets.size());
  double best = 1e300;
  for (int r = 0; r < repeat; ++r) {
    const Clock::time_point start = Clock::now();
    for (std::size_t i = 0; i < sets.size(); ++i) verdicts[i] = classify(sets[i]) ? 1 : 0;
    const double ns = std::chrono::duration<double, std::nano>(Clock::now() - start).count();
    best = std::min(best, ns);
  }
  row.ns_per_set = best / static_cast<double>(sets.size());
  for (std::size_t i = 0; i < sets.size(); ++i) row.yes += verdicts[i];
  if (reference != nullptr) {
    row.false_yes = 0;
    for (std::size_t i = 0; i < sets.size(); ++i) row.false_yes += (verdicts[i] && !(*reference)[i]);
  }
  return row;
}

void RunSetup(const char* title, const std::vector<Grasp>& sets, int repeat, double paper_ms,
              int paper_antipodal, int paper_fc) {
  const double length = LargestRadius(sets);
  std::vector<Row> rows;

  // The exact-cone verdict is the reference every other method is checked against.
  grasp::ForceClosureSolver exact({0, length});
  std::vector<char> reference(sets.size());
  for (std::size_t i = 0; i < sets.size(); ++i) reference[i] = exact.CalcForceClosure(sets[i]);

  long antipodal = 0;
  for (const Grasp& g : sets) antipodal += grasp::CalcGeometricForceClosure(g).antipodal;

  Row paper = Measure("paper's test (three-point confirmed, sound)", sets, repeat, &reference,
                      [](const Grasp& g) { return grasp::CalcGeometricForceClosure(g).force_closure; });
  paper.antipodal = antipodal;
  rows.push_back(paper);
  grasp::GeometricOptions as_printed;
  as_printed.confirm_three_point = false;
  Row printed = Measure("paper's test as printed (eqs. 25-26 unconfirmed)", sets, repeat, &reference,
                        [&](const Grasp& g) {
                          return grasp::CalcGeometricForceClosure(g, as_printed).force_closure;
                        });
  printed.antipodal = antipodal;
  rows.push_back(printed);
  rows.push_back(Measure("exact test, exact circular cones", sets, repeat, &reference,
                         [&](const Grasp& g) { return exact.CalcForceClosure(g); }));
  for (int edges : {32, 16, 8}) {
    grasp::ForceClosureSolver linear({edges, length});
    rows.push_back(Measure("exact test, " + std::to_string(edges) + "-edge inscribed cones", sets,
                           repeat, &reference,
                           [&](const Grasp& g) { return linear.CalcForceClosure(g); }));
  }
  QhullTest qhull(8);
  rows.push_back(Measure("Qhull convex hull per set, 8-edge cones (GraspIt!-style)", sets, 1,
                         &reference, [&](const Grasp& g) { return qhull.IsForceClosure(g, length); }));

  std::printf("\n### %s: %zu sets (paper: %d antipodal, %d force closure, %.0f ms)\n\n", title,
              sets.size(), paper_antipodal, paper_fc, paper_ms);
  std::printf("| method | antipodal | force closure | false yes | ns/set | ms per 10,000 | vs paper |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    const double ms = r.ns_per_set * 1e4 / 1e6;
    std::printf("| %s | %s | %ld | %ld | %.0f | %.3f | %.0fx |\n", r.method.c_str(),
                r.antipodal >= 0 ? std::to_string(r.antipodal).c_str() : "-", r.yes, r.false_yes,
                r.ns_per_set, ms, paper_ms / ms);
  }

  // Quality measures of the exact-cone force-closure grasps.
  std::vector<Grasp> closed;
  for (std::size_t i = 0; i < sets.size(); ++i)
    if (reference[i]) closed.push_back(sets[i]);
  if (!closed.empty()) {
    for (int edges : {0, 32}) {
      grasp::ForceClosureSolver solver({edges, length});
      const Clock::time_point t0 = Clock::now();
      double sum_eps = 0;
      for (const Grasp& g : closed) sum_eps += solver.CalcEpsilon(g);
      const Clock::time_point t1 = Clock::now();
      double sum_mu = 0;
      long finite_mu = 0;  // sets closed by exact cones may not close with 32 edges
      for (const Grasp& g : closed) {
        const double mu = solver.CalcMinFriction(g);
        if (std::isfinite(mu)) {
          sum_mu += mu;
          ++finite_mu;
        }
      }
      const Clock::time_point t2 = Clock::now();
      std::printf("\nquality (%s cones) over %zu force-closure sets: epsilon %.0f ns/grasp (mean %.4f), "
                  "min_mu %.0f ns/grasp (mean %.4f)\n",
                  edges == 0 ? "exact" : "32-edge", closed.size(),
                  std::chrono::duration<double, std::nano>(t1 - t0).count() / closed.size(),
                  sum_eps / closed.size(),
                  std::chrono::duration<double, std::nano>(t2 - t1).count() / closed.size(),
                  finite_mu > 0 ? sum_mu / finite_mu : 0.0);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  int sets = 10000, repeat = 5;
  std::uint64_t seed = 2024;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--sets")) sets = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--repeat")) repeat = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--seed")) seed = std::strtoull(argv[i + 1], nullptr, 10);
    else { std::fprintf(stderr, "usage: %s [--sets N] [--repeat R] [--seed S]\n", argv[0]); return 2; }
  }
  std::printf("bench_force_closure: %d sets per setup, best of %d runs, seed %llu, one thread\n",
              sets, repeat, static_cast<unsigned long long>(seed));
  RunSetup("Cylinder (d 0.6 m, h 1.0 m, mu 0.6)", CylinderSets(sets, seed), repeat, 103, 842, 302);
  RunSetup("Sphere (r 0.5 m, mu 0.4, thumb fixed, others opposite)", SphereSets(sets, seed), repeat, 283,
           2455, 1178);
  return 0;
}
