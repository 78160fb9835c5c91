// What parsing a mesh in the graspd-mesh-parser child costs next to parsing it in
// process: a 12-triangle cube, assimp's Wuson.stl and a generated ~100,000-triangle
// binary STL, all from memory (as requests send them). Prints, per mesh, the
// median and best of R runs of the parse alone and of the whole load with the
// service's default 20,000 samples.
//
// usage: bench_mesh_sandbox [--repeat R]
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "grasp/object_model.h"
#include "mesh_sandbox.h"

namespace {

using Clock = std::chrono::steady_clock;

// A closed UV sphere of about `triangles` triangles as binary STL bytes.
std::string SphereStl(int triangles) {
  const int rings = static_cast<int>(std::sqrt(triangles / 2.0));
  const int segments = triangles / (2 * rings);
  std::string facets;
  std::uint32_t count = 0;
  const auto vertex = [&](int i, int j) {
    const double theta = M_PI * i / rings;
    const double phi = 2 * M_PI * j / segments;
    return Eigen::Vector3f(static_cast<float>(0.1 * std::sin(theta) * std::cos(phi)),
                           static_cast<float>(0.1 * std::sin(theta) * std::sin(phi)),
                           static_cast<float>(0.1 * std::cos(theta)));
  };
  const auto facet = [&](const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
    if ((b - a).cross(c - a).norm() == 0.0f) return;
    for (const Eigen::Vector3f* v : {&a, &a, &b, &c}) {  // normal slot (ignored) + 3 vertices
      facets.append(reinterpret_cast<const char*>(v->data()), 12);
    }
    facets.append(2, '\0');
    ++count;
  };
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      facet(vertex(i, j), vertex(i + 1, j), vertex(i + 1, j + 1));
      facet(vertex(i, j), vertex(i + 1, j + 1), vertex(i, j + 1));
    }
  }
  std::string out(80, '\0');
  out.append(reinterpret_cast<const char*>(&count), 4);
  return out + facets;
}

std::string CubeStl() {
  std::ostringstream o;
  o << "solid cube\n";
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  const auto corner = [](int i) {
    return Eigen::Vector3d((i & 1) ? 0.05 : -0.05, (i & 2) ? 0.05 : -0.05, (i & 4) ? 0.05 : -0.05);
  };
  for (const auto& q : quads) {
    for (const auto& tri : {std::array<int, 3>{q[0], q[1], q[2]}, std::array<int, 3>{q[0], q[2], q[3]}}) {
      o << "facet normal 0 0 0\nouter loop\n";
      for (int k : tri) o << "vertex " << corner(k).x() << " " << corner(k).y() << " " << corner(k).z() << "\n";
      o << "endloop\nendfacet\n";
    }
  }
  o << "endsolid cube\n";
  return o.str();
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

struct Timing {
  double median_ms;
  double best_ms;
};

Timing Measure(int repeat, const std::function<void()>& fn) {
  std::vector<double> ms;
  for (int r = 0; r < repeat; ++r) {
    const Clock::time_point start = Clock::now();
    fn();
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms.front()};
}

}  // namespace

int main(int argc, char** argv) {
  int repeat = 15;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--repeat") == 0) repeat = std::max(1, std::atoi(argv[i + 1]));
  }
  grasp::service::MeshSandboxLimits limits;
  limits.parser_path = GRASPD_MESH_PARSER_PATH;
  const grasp::SamplingOptions sampling{20000, 1};
  struct Mesh {
    const char* name;
    std::string bytes;
  };
  const std::vector<Mesh> meshes = {{"cube (ASCII STL)", CubeStl()},
                                    {"Wuson.stl", ReadFile("/usr/share/assimp/models/STL/Wuson.stl")},
                                    {"UV sphere (binary STL)", SphereStl(100000)}};
  std::printf("median / best of %d, ms; parse = assimp stage only, load = parse + model + 20,000 samples\n\n",
              repeat);
  std::printf("| mesh | triangles | bytes | parse in-process | parse sandboxed | load in-process | load sandboxed | overhead |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (const Mesh& mesh : meshes) {
    const grasp::service::MeshSource source = grasp::service::MeshSource::FromBytes(mesh.bytes, "stl");
    const auto model = grasp::ObjectModel::LoadMeshFromMemory(mesh.bytes, "stl", grasp::LengthUnit::kMetre, sampling);
    const Timing parse_local = Measure(repeat, [&] {
      grasp::ReadMeshSoupFromMemory(mesh.bytes, "stl", grasp::LengthUnit::kMetre);
    });
    const Timing parse_boxed = Measure(repeat, [&] {
      grasp::service::ParseMeshInSandbox(source, grasp::LengthUnit::kMetre, limits);
    });
    const Timing load_local = Measure(repeat, [&] {
      grasp::ObjectModel::LoadMeshFromMemory(mesh.bytes, "stl", grasp::LengthUnit::kMetre, sampling);
    });
    const Timing load_boxed = Measure(repeat, [&] {
      grasp::service::LoadMeshSandboxed(source, grasp::LengthUnit::kMetre, sampling, "", limits);
    });
    std::printf("| %s | %lld | %zu | %.2f / %.2f | %.2f / %.2f | %.2f / %.2f | %.2f / %.2f | +%.2f ms |\n", mesh.name,
                static_cast<long long>(model->report().triangles), mesh.bytes.size(), parse_local.median_ms,
                parse_local.best_ms, parse_boxed.median_ms, parse_boxed.best_ms, load_local.median_ms,
                load_local.best_ms, load_boxed.median_ms, load_boxed.best_ms,
                load_boxed.median_ms - load_local.median_ms);
  }
  return 0;
}
