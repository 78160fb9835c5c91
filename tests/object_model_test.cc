#include "grasp/object_model.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "grasp/mesh_geometry.h"
#include "scratch_dir.h"

namespace grasp {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = std::numbers::pi;
const std::string kModels = "/usr/share/assimp/models/";

// Samples of an analytic primitive lie on it to rounding.
constexpr double kOnSurfaceTol = 1e-12;
// Unit normals are unit to rounding.
constexpr double kUnitTol = 1e-12;
// Exact formulas against our sums.
constexpr double kFormulaRelTol = 1e-12;
// assimp stores coordinates as float: in-memory meshes written in double agree
// with double references to about float epsilon.
constexpr double kFloatRelTol = 1e-6;

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

std::string AllWarnings(const ObjectReport& report) {
  std::string all;
  for (const std::string& w : report.warnings) all += w + "; ";
  return all;
}

bool HasWarning(const ObjectReport& report, const std::string& part) {
  return std::any_of(report.warnings.begin(), report.warnings.end(),
                     [&](const std::string& w) { return Contains(w, part); });
}

std::string Describe(const ObjectReport& r) {
  std::ostringstream out;
  out << r.source << ": tris " << r.triangles << " degenerate " << r.degenerate_triangles_dropped
      << " area " << r.area << " volume " << r.volume << " watertight " << r.watertight
      << " manifold " << r.manifold << " centroid(" << r.centroid_kind
      << ") " << r.p_OCentroid.transpose() << " L " << r.characteristic_length << " bbox "
      << r.bbox_min_O.transpose() << " / " << r.bbox_max_O.transpose() << " warnings:";
  for (const std::string& w : r.warnings) out << " [" << w << "]";
  return out.str();
}

// Expects `fn` to throw an exception of type E whose message contains every part.
template <typename E, typename Fn>
void ExpectThrowWith(Fn&& fn, const std::vector<std::string>& parts) {
  try {
    fn();
    ADD_FAILURE() << "no exception; expected one mentioning '" << parts.front() << "'";
  } catch (const E& e) {
    for (const std::string& part : parts) {
      EXPECT_TRUE(Contains(e.what(), part)) << "message '" << e.what() << "' lacks '" << part
                                            << "'";
    }
  }
}

// ---------------------------------------------------------------------------------
// Independent references written for the tests.

// Ray-parity inside test (Moeller-Trumbore), along a fixed irrational direction to
// avoid hitting edges of axis-aligned meshes.
bool InsideByParity(const ObjectModel& model, const Eigen::Vector3d& p) {
  const Eigen::Vector3d dir = Eigen::Vector3d(0.5773, 0.4142, 0.7071).normalized();
  int hits = 0;
  for (const Eigen::Vector3i& t : model.triangles()) {
    const Eigen::Vector3d& a = model.vertices()[t[0]];
    const Eigen::Vector3d e1 = model.vertices()[t[1]] - a;
    const Eigen::Vector3d e2 = model.vertices()[t[2]] - a;
    const Eigen::Vector3d h = dir.cross(e2);
    const double det = e1.dot(h);
    if (std::abs(det) < 1e-300) continue;
    const Eigen::Vector3d s = p - a;
    const double u = s.dot(h) / det;
    if (u < 0.0 || u > 1.0) continue;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = dir.dot(q) / det;
    if (v < 0.0 || u + v > 1.0) continue;
    if (e2.dot(q) / det > 0.0) ++hits;
  }
  return hits % 2 == 1;
}

// Fraction of `count` samples whose point nudged along +n is inside (parity).
double FractionInsideAlongNormal(const ObjectModel& model, int count, double step) {
  int inside = 0;
  const int n = std::min<int>(count, static_cast<int>(model.samples().size()));
  for (int i = 0; i < n; ++i) {
    const SurfaceSample& s = model.samples()[static_cast<std::size_t>(i)];
    if (InsideByParity(model, s.p_OS + step * s.n_O)) ++inside;
  }
  return static_cast<double>(inside) / n;
}

std::string CubeObj(double half, const std::string& extra_vertices = "",
                    const std::string& extra_faces = "") {
  std::ostringstream o;
  o.precision(17);
  for (int i = 0; i < 8; ++i) {
    o << "v " << ((i & 1) ? half : -half) << " " << ((i & 2) ? half : -half) << " "
      << ((i & 4) ? half : -half) << "\n";
  }
  o << extra_vertices;
  // Outward (counter-clockwise seen from outside) quads, 1-based.
  o << "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n" << extra_faces;
  return o.str();
}

struct Icosphere {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;  // outward winding
};

// An icosahedron subdivided `levels` times, vertices pushed onto the sphere.
Icosphere MakeIcosphere(double radius, int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  Icosphere s;
  s.vertices = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  s.triangles = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (Eigen::Vector3d& v : s.vertices) v = radius * v.normalized();
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> midpoint;
    const auto mid = [&](int a, int b) {
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      const Eigen::Vector3d m = (s.vertices[a] + s.vertices[b]).normalized() * radius;
      s.vertices.push_back(m);
      const int index = static_cast<int>(s.vertices.size()) - 1;
      midpoint[key] = index;
      return index;
    };
    std::vector<Eigen::Vector3i> next;
    for (const Eigen::Vector3i& f : s.triangles) {
      const int ab = mid(f[0], f[1]);
      const int bc = mid(f[1], f[2]);
      const int ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    s.triangles = next;
  }
  return s;
}

std::string ToObj(const Icosphere& s, const Eigen::Vector3d& offset, bool reverse,
                  int rewind_every = 0) {
  std::ostringstream o;
  o.precision(17);
  for (const Eigen::Vector3d& v : s.vertices) {
    o << "v " << v.x() + offset.x() << " " << v.y() + offset.y() << " " << v.z() + offset.z()
      << "\n";
  }
  int i = 0;
  for (const Eigen::Vector3i& f : s.triangles) {
    const bool flip = reverse != (rewind_every > 0 && i++ % rewind_every == 0);
    if (flip) {
      o << "f " << f[0] + 1 << " " << f[2] + 1 << " " << f[1] + 1 << "\n";
    } else {
      o << "f " << f[0] + 1 << " " << f[1] + 1 << " " << f[2] + 1 << "\n";
    }
  }
  return o.str();
}

// Reference area and volume of a triangle mesh given with outward winding.
void ReferenceAreaVolume(const Icosphere& s, double* area, double* volume) {
  *area = 0.0;
  *volume = 0.0;
  for (const Eigen::Vector3i& f : s.triangles) {
    const Eigen::Vector3d& a = s.vertices[f[0]];
    const Eigen::Vector3d& b = s.vertices[f[1]];
    const Eigen::Vector3d& c = s.vertices[f[2]];
    *area += 0.5 * (b - a).cross(c - a).norm();
    *volume += a.dot(b.cross(c)) / 6.0;
  }
}

void ExpectUnitInwardNormalsAndOnSurface(const ObjectModel& model, double tol) {
  ASSERT_FALSE(model.samples().empty());
  for (std::size_t i = 0; i < model.samples().size(); i += 7) {
    const SurfaceSample& s = model.samples()[i];
    EXPECT_NEAR(s.n_O.norm(), 1.0, kUnitTol) << "sample " << i;
    EXPECT_LE(model.CalcDistanceToSurface(s.p_OS), tol) << "sample " << i;
  }
}

// ---------------------------------------------------------------------------------
// Files assimp ships as broken.

TEST(ObjectModelInvalidFiles, EveryFileFailsCleanlyOrLoadsWithWarnings) {
  int files = 0;
  int rejected = 0;
  for (const fs::directory_entry& entry : fs::directory_iterator(kModels + "invalid")) {
    if (!entry.is_regular_file()) continue;
    ++files;
    const std::string path = entry.path().string();
    const std::string file = entry.path().filename().string();
    if (file == "malformed2.obj") {
      // A cube with one empty face and a missing material: assimp recovers an open
      // box of five quads, which is a loadable open mesh with warnings.
      std::shared_ptr<const ObjectModel> model;
      ASSERT_NO_THROW(model = ObjectModel::LoadMesh(path, LengthUnit::kMetre, {100, 1}));
      EXPECT_EQ(model->report().triangles, 10);
      EXPECT_FALSE(model->report().watertight);
      EXPECT_EQ(model->report().centroid_kind, "area");
      EXPECT_TRUE(HasWarning(model->report(), "open")) << Describe(model->report());
      EXPECT_TRUE(HasWarning(model->report(), "assimp: Obj: Ignoring empty face"))
          << Describe(model->report());
      continue;
    }
    try {
      ObjectModel::LoadMesh(path, LengthUnit::kMetre, {100, 1});
      ADD_FAILURE() << path << " loaded";
    } catch (const std::exception& e) {
      ++rejected;
      EXPECT_TRUE(Contains(e.what(), path)) << e.what();
    }
  }
  EXPECT_GE(files, 15);
  EXPECT_EQ(rejected, files - 1);
}

TEST(ObjectModelInvalidFiles, SpecificMessages) {
  // assimp's own message is passed on.
  ExpectThrowWith<std::runtime_error>(
      [] { ObjectModel::LoadMesh(kModels + "invalid/malformed.obj", LengthUnit::kMetre); },
      {kModels + "invalid/malformed.obj", "assimp:", "Invalid face index"});
  // A face count assimp would allocate for during minutes, refused up front.
  ExpectThrowWith<std::runtime_error>(
      [] { ObjectModel::LoadMesh(kModels + "invalid/OutOfMemory.off", LengthUnit::kMetre); },
      {"OutOfMemory.off", "OFF header declares 353535235358 vertices and 6 faces"});
  // Faces without indices would trip an assertion inside assimp's triangulation
  // (an abort) without assimp's validation step first.
  ExpectThrowWith<std::runtime_error>(
      [] {
        ObjectModel::LoadMeshFromMemory("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n0\n0\n" + std::string(4000, ' '),
                                        "off", LengthUnit::kMetre);
      },
      {"<memory>.off", "Validation failed"});
  ExpectThrowWith<std::runtime_error>(
      [] { ObjectModel::LoadMesh(kModels + "invalid/readme.txt", LengthUnit::kMetre); },
      {"readme.txt", "No suitable reader"});
  ExpectThrowWith<std::runtime_error>(
      [] { ObjectModel::LoadMesh("/nonexistent/dir/part.stl", LengthUnit::kMetre); },
      {"/nonexistent/dir/part.stl", "no such file"});
  ExpectThrowWith<std::runtime_error>(
      [] { ObjectModel::LoadMesh(kModels + "invalid", LengthUnit::kMetre); },
      {kModels + "invalid", "not a regular file"});
  // Points only: nothing is left once points are dropped.
  ExpectThrowWith<std::runtime_error>(
      [] { ObjectModel::LoadMesh(kModels + "PLY/points.ply", LengthUnit::kMetre); },
      {"points.ply"});
}

TEST(ObjectModelInvalidFiles, InfiniteCoordinatesAreRejected) {
  const std::string path = kModels + "glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb";
  ExpectThrowWith<std::invalid_argument>(
      [&] { ObjectModel::LoadMesh(path, LengthUnit::kMetre); },
      {path, "NaN or infinite coordinate", "inf"});
  ExpectThrowWith<std::invalid_argument>(
      [] {
        ObjectModel::LoadMeshFromMemory(CubeObj(1.0, "v nan 0 0\n", "f 9 1 2\n"), "obj",
                                        LengthUnit::kMetre);
      },
      {"<memory>.obj", "vertex", "NaN or infinite"});
}

// Objects no plan could use (contacts beyond kMaxCoordinate, or torques lost in
// rounding) are refused when built, not on every plan.
TEST(ObjectModelSize, ObjectsOutsideThePlannableSizeAreRefused) {
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::MakeSphere(1e7); },
                                         {"sphere:radius=1e+07", "1e+07 m from its centroid", "unit"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::MakeSphere(1e-300); }, {"1e-300"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::MakeCylinder(1.0, 3e6); }, {"cylinder", "1500000"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::MakeBox(Eigen::Vector3d(1e-7, 1e-7, 1e-7)); },
                                         {"box", "8.66"});
  ExpectThrowWith<std::invalid_argument>(
      [] { ObjectModel::LoadMeshFromMemory(CubeObj(7e5), "obj", LengthUnit::kMetre); },
      {"<memory>.obj", "its surface reaches 12124", "m from its centroid", "unit"});
  // Wider than any accepted object could be: refused before its vertices are welded.
  ExpectThrowWith<std::invalid_argument>(
      [] { ObjectModel::LoadMeshFromMemory(CubeObj(1e7), "obj", LengthUnit::kMetre); },
      {"<memory>.obj", "its vertices span 2e+07 m", "unit"});
  // The limits themselves are accepted.
  EXPECT_EQ(ObjectModel::MakeSphere(kMaxObjectSize)->report().characteristic_length, kMaxObjectSize);
  EXPECT_EQ(ObjectModel::MakeSphere(kMinObjectSize)->report().characteristic_length, kMinObjectSize);
}

// ---------------------------------------------------------------------------------
// Real meshes shipped with assimp.

struct RealMesh {
  std::string relative_path;
  bool closed;  // watertight and manifold, hence a volume centroid
};

class ObjectModelRealMeshTest : public ::testing::TestWithParam<RealMesh> {};

TEST_P(ObjectModelRealMeshTest, LoadsWithSensibleReport) {
  const RealMesh& param = GetParam();
  const std::string path = kModels + param.relative_path;
  const SamplingOptions sampling{2000, 7};
  const std::shared_ptr<const ObjectModel> model =
      ObjectModel::LoadMesh(path, LengthUnit::kMetre, sampling);
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.source, path);
  EXPECT_EQ(r.name, path);
  EXPECT_EQ(r.kind, "mesh");
  EXPECT_GT(r.triangles, 0);
  EXPECT_EQ(static_cast<std::size_t>(r.triangles), model->triangles().size());
  EXPECT_GT(r.area, 0.0);
  EXPECT_TRUE((r.bbox_max_O.array() > r.bbox_min_O.array()).all());
  EXPECT_EQ(model->samples().size(), 2000u);
  EXPECT_EQ(r.watertight && r.manifold, param.closed);
  const double diagonal = (r.bbox_max_O - r.bbox_min_O).norm();
  // Vertices reach every face of the box, so some vertex is at least half the
  // largest extent away from any point inside it.
  EXPECT_GE(r.characteristic_length,
            0.5 * (r.bbox_max_O - r.bbox_min_O).maxCoeff() * (1.0 - 1e-12));
  EXPECT_LE(r.characteristic_length, diagonal * (1.0 + 1e-12));
  // Samples lie on their triangle and carry its unit inward normal.
  for (std::size_t i = 0; i < model->samples().size(); i += 50) {
    const SurfaceSample& s = model->samples()[i];
    ASSERT_GE(s.triangle, 0);
    ASSERT_LT(s.triangle, r.triangles);
    EXPECT_NEAR(s.n_O.norm(), 1.0, kUnitTol);
    EXPECT_LE(model->CalcDistanceToSurface(s.p_OS), 1e-9 * diagonal);
  }
  if (param.closed) {
    EXPECT_EQ(r.centroid_kind, "volume");
    EXPECT_GT(r.volume, 0.0);
    EXPECT_TRUE((r.p_OCentroid.array() >= r.bbox_min_O.array()).all());
    EXPECT_TRUE((r.p_OCentroid.array() <= r.bbox_max_O.array()).all());
    // Inward normals: a point nudged along +n from a sample is inside.
    EXPECT_GT(FractionInsideAlongNormal(*model, 200, 1e-5 * diagonal), 0.97);
    EXPECT_LT(FractionInsideAlongNormal(
                  *model, 200, -1e-5 * diagonal),  // and along -n is outside
              0.03);
  } else {
    EXPECT_EQ(r.centroid_kind, "area");
    EXPECT_EQ(r.volume, 0.0);
    EXPECT_TRUE(HasWarning(r, "open") || HasWarning(r, "non-manifold"));
  }
  // Inward on the whole: normals point back towards the centroid on average.
  double inwardness = 0.0;
  for (const SurfaceSample& s : model->samples()) inwardness += s.n_O.dot(s.p_OS - r.p_OCentroid);
  EXPECT_LT(inwardness, 0.0);
}

INSTANTIATE_TEST_SUITE_P(
    AssimpModels, ObjectModelRealMeshTest,
    // Wuson has real openings (412 boundary edges in every format); the duck and
    // the glTF box are closed.
    ::testing::Values(RealMesh{"OBJ/WusonOBJ.obj", false}, RealMesh{"OBJ/spider.obj", false},
                    RealMesh{"STL/sphereWithHole.stl", false}, RealMesh{"STL/Wuson.stl", false},
                    RealMesh{"PLY/Wuson.ply", false}, RealMesh{"OFF/Wuson.off", false},
                    RealMesh{"glTF2/BoxTextured-glTF/BoxTextured.gltf", true},
                    RealMesh{"Collada/duck.dae", true}),
    [](const ::testing::TestParamInfo<RealMesh>& info) {
      std::string name = fs::path(info.param.relative_path).filename().string();
      std::replace_if(name.begin(), name.end(), [](char c) { return !std::isalnum(c); }, '_');
      return name;
    });

TEST(ObjectModelRealMeshes, WusonIsTheSameInEveryFormat) {
  // Same model in four formats (PLY splits vertices per face; the weld must undo it).
  const auto stl = ObjectModel::LoadMesh(kModels + "STL/Wuson.stl", LengthUnit::kMetre, {10, 1});
  for (const char* other : {"OBJ/WusonOBJ.obj", "PLY/Wuson.ply", "OFF/Wuson.off"}) {
    const auto model = ObjectModel::LoadMesh(kModels + other, LengthUnit::kMetre, {10, 1});
    SCOPED_TRACE(Describe(model->report()));
    EXPECT_EQ(model->report().triangles, stl->report().triangles);
    EXPECT_NEAR(model->report().area, stl->report().area, 1e-5 * stl->report().area);
    EXPECT_NEAR(model->report().volume, stl->report().volume, 1e-5 * stl->report().volume);
    EXPECT_LT((model->report().p_OCentroid - stl->report().p_OCentroid).norm(),
              1e-5 * stl->report().characteristic_length);
  }
  // Open, yet nearly closed: the parity test still sees inward normals almost always
  // (OFF's file winding is the reverse of the others and gets flipped).
  for (const char* file : {"STL/Wuson.stl", "OFF/Wuson.off"}) {
    const auto model = ObjectModel::LoadMesh(kModels + file, LengthUnit::kMetre, {300, 4});
    EXPECT_GT(FractionInsideAlongNormal(*model, 300, 1e-6), 0.9) << file;
  }
  EXPECT_TRUE(HasWarning(
      ObjectModel::LoadMesh(kModels + "OFF/Wuson.off", LengthUnit::kMetre, {1, 1})->report(),
      "flipped"));
}

TEST(ObjectModelRealMeshes, SphereWithHoleIsOpenWithAreaCentroid) {
  const auto model =
      ObjectModel::LoadMesh(kModels + "STL/sphereWithHole.stl", LengthUnit::kMetre, {4000, 3});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_FALSE(r.watertight);
  EXPECT_EQ(r.centroid_kind, "area");
  EXPECT_TRUE(HasWarning(r, "open (not watertight)"));
  // Reference area centroid summed here.
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  double area = 0.0;
  for (const Eigen::Vector3i& t : model->triangles()) {
    const Eigen::Vector3d& a = model->vertices()[t[0]];
    const Eigen::Vector3d& b = model->vertices()[t[1]];
    const Eigen::Vector3d& c = model->vertices()[t[2]];
    const double dA = 0.5 * (b - a).cross(c - a).norm();
    area += dA;
    moment += dA * (a + b + c) / 3.0;
  }
  EXPECT_NEAR(r.area, area, kFormulaRelTol * area);
  EXPECT_LT((r.p_OCentroid - moment / area).norm(), 1e-9 * r.characteristic_length);
  // Open but nearly a sphere: the inward normals point at the centroid side.
  double sum = 0.0;
  for (const SurfaceSample& s : model->samples()) sum += s.n_O.dot(s.p_OS - r.p_OCentroid);
  EXPECT_LT(sum, 0.0);
}

// Reference: assimp's own PreTransformVertices flattens the node tree; bounding box
// and area of the result must match ours.
void ExpectSameAsPreTransformed(const std::string& path, double unit_scale) {
  Assimp::Importer importer;
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_PreTransformVertices);
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d hi = -lo;
  double area = 0.0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh& mesh = *scene->mMeshes[m];
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      if (mesh.mFaces[f].mNumIndices != 3) continue;
      Eigen::Vector3d p[3];
      for (int j = 0; j < 3; ++j) {
        const aiVector3D& v = mesh.mVertices[mesh.mFaces[f].mIndices[j]];
        p[j] = unit_scale * Eigen::Vector3d(v.x, v.y, v.z);
        lo = lo.cwiseMin(p[j]);
        hi = hi.cwiseMax(p[j]);
      }
      area += 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm();
    }
  }
  const auto model = ObjectModel::LoadMesh(
      path, unit_scale == 1.0 ? LengthUnit::kMetre : LengthUnit::kMillimetre, {100, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  const double size = (hi - lo).norm();
  EXPECT_LT((r.bbox_min_O - lo).norm(), kFloatRelTol * size);
  EXPECT_LT((r.bbox_max_O - hi).norm(), kFloatRelTol * size);
  // Degenerate triangles add (almost) nothing to the reference's area.
  EXPECT_NEAR(r.area, area, 1e-5 * area);
}

TEST(ObjectModelRealMeshes, MultiMeshScenesMergeEveryMeshWithItsTransform) {
  // The glTF2 engine: 34 meshes under a node hierarchy with transforms.
  const std::string engine = kModels + "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb";
  ExpectSameAsPreTransformed(engine, 0.001);
  EXPECT_GT(ObjectModel::LoadMesh(engine, LengthUnit::kMillimetre, {1, 1})->report().triangles,
            70000);
  ExpectSameAsPreTransformed(kModels + "Collada/duck.dae", 1.0);
  // The spider: 19 separate OBJ groups, all kept.
  ExpectSameAsPreTransformed(kModels + "OBJ/spider.obj", 1.0);
  const auto spider = ObjectModel::LoadMesh(kModels + "OBJ/spider.obj", LengthUnit::kMetre, {10, 1});
  EXPECT_EQ(spider->report().triangles + spider->report().degenerate_triangles_dropped, 1368);
}

TEST(ObjectModelRealMeshes, ScaleOptionScalesEverything) {
  const std::string path = kModels + "STL/Wuson.stl";
  const auto m = ObjectModel::LoadMesh(path, LengthUnit::kMetre, {50, 5});
  const auto mm = ObjectModel::LoadMesh(path, LengthUnit::kMillimetre, {50, 5});
  const auto cm = ObjectModel::FromSpec(path + ":scale=cm", {50, 5});
  constexpr double kScaleRelTol = 1e-12;
  EXPECT_NEAR(mm->report().area, 1e-6 * m->report().area, kScaleRelTol * 1e-6 * m->report().area);
  EXPECT_NEAR(mm->report().volume, 1e-9 * m->report().volume,
              kScaleRelTol * 1e-9 * m->report().volume);
  EXPECT_NEAR(mm->report().characteristic_length, 1e-3 * m->report().characteristic_length,
              kScaleRelTol * m->report().characteristic_length);
  EXPECT_NEAR(cm->report().characteristic_length, 1e-2 * m->report().characteristic_length,
              kScaleRelTol * m->report().characteristic_length);
  EXPECT_LT((mm->report().bbox_max_O - 1e-3 * m->report().bbox_max_O).norm(),
            1e-12 * m->report().characteristic_length);
  EXPECT_LT((mm->samples()[3].p_OS - 1e-3 * m->samples()[3].p_OS).norm(),
            1e-12 * m->report().characteristic_length);
  EXPECT_EQ(MetresPer(LengthUnit::kMillimetre), 0.001);
  EXPECT_EQ(ParseLengthUnit("cm"), LengthUnit::kCentimetre);
}

// ---------------------------------------------------------------------------------
// Analytic primitives.

TEST(ObjectModelPrimitives, SphereReportAndSamples) {
  const double r = 0.5;
  const auto model = ObjectModel::MakeSphere(r, {20000, 11});
  const ObjectReport& rep = model->report();
  EXPECT_EQ(rep.kind, "sphere");
  EXPECT_EQ(rep.source, "sphere:radius=0.5");
  EXPECT_NEAR(rep.area, 4 * kPi * r * r, kFormulaRelTol);
  EXPECT_NEAR(rep.volume, 4.0 / 3.0 * kPi * r * r * r, kFormulaRelTol);
  EXPECT_EQ(rep.p_OCentroid, Eigen::Vector3d::Zero());
  EXPECT_EQ(rep.characteristic_length, r);
  EXPECT_EQ(rep.bbox_max_O, Eigen::Vector3d::Constant(r));
  EXPECT_TRUE(model->vertices().empty());
  ExpectUnitInwardNormalsAndOnSurface(*model, kOnSurfaceTol);
  int upper_quarter = 0;
  for (const SurfaceSample& s : model->samples()) {
    EXPECT_LT((s.n_O + s.p_OS / r).norm(), 1e-12);  // inward radial
    EXPECT_EQ(s.triangle, -1);
    if (s.p_OS.z() > 0.5 * r) ++upper_quarter;
  }
  // The cap z > r/2 holds a quarter of the area; 5 sigma for a fixed seed.
  const double n = 20000.0;
  EXPECT_NEAR(upper_quarter / n, 0.25, 5.0 * std::sqrt(0.25 * 0.75 / n));
}

TEST(ObjectModelPrimitives, CylinderReportAndCapFraction) {
  const double r = 0.3;
  const double h = 1.0;
  const auto model = ObjectModel::FromSpec("cylinder:radius=0.3,height=1.0", {20000, 5});
  const ObjectReport& rep = model->report();
  EXPECT_EQ(rep.kind, "cylinder");
  const double area = 2 * kPi * r * h + 2 * kPi * r * r;
  EXPECT_NEAR(rep.area, area, kFormulaRelTol);
  EXPECT_NEAR(rep.volume, kPi * r * r * h, kFormulaRelTol);
  EXPECT_NEAR(rep.characteristic_length, std::sqrt(r * r + 0.25 * h * h), kFormulaRelTol);
  EXPECT_EQ(rep.bbox_min_O, Eigen::Vector3d(-r, -r, -0.5 * h));
  ExpectUnitInwardNormalsAndOnSurface(*model, kOnSurfaceTol);
  int top = 0, bottom = 0;
  for (const SurfaceSample& s : model->samples()) {
    const Eigen::Vector3d inside = s.p_OS + 1e-6 * s.n_O;
    EXPECT_LT(std::hypot(inside.x(), inside.y()), r);
    EXPECT_LT(std::abs(inside.z()), 0.5 * h);
    if (std::abs(s.p_OS.z() - 0.5 * h) < 1e-15 && s.n_O.z() == -1.0) ++top;
    if (std::abs(s.p_OS.z() + 0.5 * h) < 1e-15 && s.n_O.z() == 1.0) ++bottom;
  }
  const double n = 20000.0;
  const double p_cap = kPi * r * r / area;
  const double sigma = std::sqrt(p_cap * (1 - p_cap) / n);
  EXPECT_NEAR(top / n, p_cap, 5 * sigma);
  EXPECT_NEAR(bottom / n, p_cap, 5 * sigma);
  EXPECT_NEAR((top + bottom) / n, 2 * kPi * r * r / area, 5 * std::sqrt(2.0) * sigma);
  // Cap points are uniform in the disc: a quarter lies within r/2 of the axis.
  int inner = 0;
  for (const SurfaceSample& s : model->samples()) {
    if (s.n_O.z() != 0.0 && std::hypot(s.p_OS.x(), s.p_OS.y()) < 0.5 * r) ++inner;
  }
  const double caps = top + bottom;
  EXPECT_NEAR(inner / caps, 0.25, 5 * std::sqrt(0.25 * 0.75 / caps));
}

TEST(ObjectModelPrimitives, BoxReportAndFaceFractions) {
  const Eigen::Vector3d size(0.1, 0.2, 0.4);
  const auto model = ObjectModel::FromSpec("box:x=0.1,y=0.2,z=0.4", {30000, 9});
  const ObjectReport& rep = model->report();
  EXPECT_EQ(rep.kind, "box");
  const double area = 2 * (0.1 * 0.2 + 0.1 * 0.4 + 0.2 * 0.4);
  EXPECT_NEAR(rep.area, area, kFormulaRelTol);
  EXPECT_NEAR(rep.volume, 0.1 * 0.2 * 0.4, kFormulaRelTol);
  EXPECT_NEAR(rep.characteristic_length, 0.5 * size.norm(), kFormulaRelTol);
  EXPECT_EQ(rep.bbox_max_O, 0.5 * size);
  ExpectUnitInwardNormalsAndOnSurface(*model, kOnSurfaceTol);
  std::map<std::pair<int, int>, int> per_face;  // (axis, sign of the inward normal)
  for (const SurfaceSample& s : model->samples()) {
    int axis = -1;
    for (int k = 0; k < 3; ++k) {
      if (s.n_O[k] != 0.0) axis = k;
    }
    ASSERT_GE(axis, 0);
    EXPECT_EQ(s.p_OS[axis], -0.5 * size[axis] * s.n_O[axis]);  // the face the normal enters
    ++per_face[{axis, static_cast<int>(s.n_O[axis])}];
  }
  const double n = 30000.0;
  for (const auto& [face, count] : per_face) {
    const int k = face.first;
    const double p = size[(k + 1) % 3] * size[(k + 2) % 3] / area;
    EXPECT_NEAR(count / n, p, 5 * std::sqrt(p * (1 - p) / n)) << "axis " << k;
  }
  EXPECT_EQ(per_face.size(), 6u);
}

TEST(ObjectModelPrimitives, DistanceToSurfaceMatchesClosedForms) {
  const auto sphere = ObjectModel::MakeSphere(1.0);
  EXPECT_NEAR(sphere->CalcDistanceToSurface({0, 0, 0}), 1.0, 1e-15);
  EXPECT_NEAR(sphere->CalcDistanceToSurface({3, 0, 4}), 4.0, 1e-15);
  const auto cylinder = ObjectModel::MakeCylinder(1.0, 2.0);
  EXPECT_NEAR(cylinder->CalcDistanceToSurface({0, 0, 0}), 1.0, 1e-15);
  EXPECT_NEAR(cylinder->CalcDistanceToSurface({0.5, 0, 0.9}), 0.1, 1e-15);   // near the cap
  EXPECT_NEAR(cylinder->CalcDistanceToSurface({4, 0, 5}), 5.0, 1e-15);       // rim
  EXPECT_NEAR(cylinder->CalcDistanceToSurface({0, 0.5, -3}), 2.0, 1e-15);    // below cap
  EXPECT_NEAR(cylinder->CalcDistanceToSurface({0, 3, 0.5}), 2.0, 1e-15);     // beside
  const auto box = ObjectModel::MakeBox({2, 4, 6});
  EXPECT_NEAR(box->CalcDistanceToSurface({0, 0, 0}), 1.0, 1e-15);
  EXPECT_NEAR(box->CalcDistanceToSurface({4, 5, 3}), std::sqrt(9.0 + 9.0), 1e-15);
}

TEST(ObjectModelPrimitives, SameSeedSameSamplesOtherSeedOthers) {
  for (const std::string spec : {"sphere:radius=0.5", "cylinder:radius=0.3,height=1",
                                 "box:x=1,y=2,z=3"}) {
    const auto a = ObjectModel::FromSpec(spec, {500, 42});
    const auto b = ObjectModel::FromSpec(spec, {500, 42});
    const auto c = ObjectModel::FromSpec(spec, {500, 43});
    int differing = 0;
    for (std::size_t i = 0; i < 500; ++i) {
      EXPECT_EQ(a->samples()[i].p_OS, b->samples()[i].p_OS) << spec;
      EXPECT_EQ(a->samples()[i].n_O, b->samples()[i].n_O) << spec;
      if (a->samples()[i].p_OS != c->samples()[i].p_OS) ++differing;
    }
    EXPECT_GT(differing, 490) << spec;
  }
}

TEST(ObjectModelPrimitives, SamplesAreFixedAcrossPlatforms) {
  // The generator is xoshiro256** seeded by splitmix64, so the stream is a fixed
  // function of the seed. Reference values from an independent implementation of
  // both (in Python): z = 1 - 2u is exact; x, y go through cos/sin.
  constexpr double kLibmTol = 1e-15;
  const auto sphere = ObjectModel::MakeSphere(1.0, {2, 1});
  const Eigen::Vector3d expected[2] = {
      {-0.9064181472835098, -0.11703444272920763, -0.40584366631770097},
      {-0.7672392069633084, 0.624001105925832, -0.148211400039445}};
  for (int i = 0; i < 2; ++i) {
    const SurfaceSample& s = sphere->samples()[static_cast<std::size_t>(i)];
    EXPECT_EQ(s.p_OS.z(), expected[i].z()) << i;
    EXPECT_NEAR(s.p_OS.x(), expected[i].x(), kLibmTol) << i;
    EXPECT_NEAR(s.p_OS.y(), expected[i].y(), kLibmTol) << i;
  }
  // The first samples do not depend on how many are drawn.
  const auto larger = ObjectModel::MakeSphere(1.0, {100, 1});
  EXPECT_EQ(sphere->samples()[0].p_OS, larger->samples()[0].p_OS);
  EXPECT_EQ(sphere->samples()[1].p_OS, larger->samples()[1].p_OS);
}

// ---------------------------------------------------------------------------------
// Meshes built in memory.

TEST(ObjectModelMemoryMeshes, IcosphereAgreesWithAnalyticSphere) {
  const double radius = 0.5;
  const Icosphere ico = MakeIcosphere(radius, 4);  // 5120 triangles
  const auto mesh = ObjectModel::LoadMeshFromMemory(ToObj(ico, Eigen::Vector3d::Zero(), false),
                                                    "obj", LengthUnit::kMetre, {5000, 2},
                                                    "icosphere");
  const auto sphere = ObjectModel::MakeSphere(radius);
  const ObjectReport& m = mesh->report();
  SCOPED_TRACE(Describe(m));
  EXPECT_EQ(m.name, "icosphere");
  EXPECT_EQ(m.source, "<memory>.obj");
  EXPECT_EQ(m.triangles, 5120);
  EXPECT_TRUE(m.watertight);
  EXPECT_TRUE(m.manifold);
  EXPECT_EQ(m.centroid_kind, "volume");
  EXPECT_TRUE(m.warnings.empty());
  double ref_area = 0.0, ref_volume = 0.0;
  ReferenceAreaVolume(ico, &ref_area, &ref_volume);
  EXPECT_NEAR(m.area, ref_area, kFloatRelTol * ref_area);
  EXPECT_NEAR(m.volume, ref_volume, kFloatRelTol * ref_volume);
  // An inscribed polyhedron at this resolution is within 0.5% of the sphere.
  constexpr double kFacetingRelTol = 5e-3;
  EXPECT_NEAR(m.area, sphere->report().area, kFacetingRelTol * sphere->report().area);
  EXPECT_NEAR(m.volume, sphere->report().volume, kFacetingRelTol * sphere->report().volume);
  EXPECT_LT(m.p_OCentroid.norm(), kFloatRelTol * radius);
  EXPECT_NEAR(m.characteristic_length, radius, kFloatRelTol * radius);
  // Samples: on the mesh, inward (towards the centre), close to the sphere.
  for (const SurfaceSample& s : mesh->samples()) {
    EXPECT_LT(s.n_O.dot(s.p_OS), 0.0);
    EXPECT_LT(sphere->CalcDistanceToSurface(s.p_OS), kFacetingRelTol * radius);
  }
  EXPECT_GT(FractionInsideAlongNormal(*mesh, 100, 1e-6), 0.97);
}

TEST(ObjectModelMemoryMeshes, InwardFileWindingIsFlipped) {
  const Icosphere ico = MakeIcosphere(0.5, 2);
  const Eigen::Vector3d offset(3.0, -2.0, 1.0);  // off the origin: the centroid must follow
  const auto outward = ObjectModel::LoadMeshFromMemory(ToObj(ico, offset, false), "obj",
                                                       LengthUnit::kMetre, {500, 1});
  const auto inward = ObjectModel::LoadMeshFromMemory(ToObj(ico, offset, true), "obj",
                                                      LengthUnit::kMetre, {500, 1});
  EXPECT_FALSE(HasWarning(outward->report(), "flipped"));
  EXPECT_TRUE(HasWarning(inward->report(), "winding was inward-facing; flipped"));
  EXPECT_NEAR(inward->report().volume, outward->report().volume, 1e-14);
  EXPECT_LT((inward->report().p_OCentroid - offset).norm(), kFloatRelTol * offset.norm());
  for (const auto& model : {outward, inward}) {
    for (const SurfaceSample& s : model->samples()) EXPECT_LT(s.n_O.dot(s.p_OS - offset), 0.0);
  }
}

// A COLLADA file with one tetrahedron (0,0,0), (x,0,0), (0,1,0), (0,0,1), id "tet",
// instanced by the `nodes` of its visual scene.
std::string TetrahedronDae(const std::string& up_axis, const std::string& x, const std::string& nodes) {
  return R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>)" + up_axis + R"(</up_axis></asset>
  <library_geometries>
    <geometry id="tet" name="tet"><mesh>
      <source id="tet-pos"><float_array id="tet-pos-array" count="12">0 0 0 )" + x + R"( 0 0 0 1 0 0 0 1</float_array>
        <technique_common><accessor source="#tet-pos-array" count="4" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common></source>
      <vertices id="tet-vtx"><input semantic="POSITION" source="#tet-pos"/></vertices>
      <triangles count="4"><input semantic="VERTEX" source="#tet-vtx" offset="0"/>
        <p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes><visual_scene id="scene">
)" + nodes + R"(
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
)";
}

TEST(ObjectModelMemoryMeshes, ColladaKeepsTheFilesOwnAxesWhateverItsUpAxis) {
  // The object frame is the file's coordinates: a Z_UP file (Blender's, most ROS
  // meshes) must not be turned to Y up.
  constexpr double kTol = 1e-6;  // COLLADA floats
  for (const char* up : {"Z_UP", "Y_UP"}) {
    const std::string dae = TetrahedronDae(up, "5", R"(<node id="n"><instance_geometry url="#tet"/></node>)");
    const auto model = ObjectModel::LoadMeshFromMemory(dae, "dae", LengthUnit::kMetre, {200, 1});
    const ObjectReport& r = model->report();
    EXPECT_TRUE((r.bbox_min_O - Eigen::Vector3d(0, 0, 0)).norm() < kTol) << up << " " << r.bbox_min_O.transpose();
    EXPECT_TRUE((r.bbox_max_O - Eigen::Vector3d(5, 1, 1)).norm() < kTol) << up << " " << r.bbox_max_O.transpose();
    EXPECT_NEAR(r.volume, 5.0 / 6.0, kTol) << up;
  }
}

TEST(ObjectModelMemoryMeshes, InconsistentTrianglesAreRewound) {
  const Icosphere ico = MakeIcosphere(0.5, 2);  // 320 triangles; every 9th reversed
  const auto model = ObjectModel::LoadMeshFromMemory(ToObj(ico, Eigen::Vector3d::Zero(), false, 9),
                                                     "obj", LengthUnit::kMetre, {2000, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_TRUE(HasWarning(r, "36 triangles wound against their neighbours; re-wound"));
  EXPECT_FALSE(HasWarning(r, "flipped"));
  double ref_area = 0.0, ref_volume = 0.0;
  ReferenceAreaVolume(ico, &ref_area, &ref_volume);
  EXPECT_NEAR(r.volume, ref_volume, kFloatRelTol * ref_volume);
  for (const SurfaceSample& s : model->samples()) EXPECT_LT(s.n_O.dot(s.p_OS), 0.0);
}

TEST(ObjectModelMemoryMeshes, DegenerateTriangleIsDroppedAndCounted) {
  // Vertex 9 is the midpoint of edge 1-2: triangle (1, 2, 9) has zero area.
  const std::string obj = CubeObj(0.5, "v 0 -0.5 -0.5\n", "f 1 2 9\n");
  const auto model = ObjectModel::LoadMeshFromMemory(obj, "obj", LengthUnit::kMetre, {100, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.degenerate_triangles_dropped, 1);
  EXPECT_EQ(r.triangles, 12);
  EXPECT_EQ(model->vertices().size(), 8u);  // the degenerate's vertex went with it
  EXPECT_TRUE(r.watertight);
  EXPECT_TRUE(HasWarning(r, "1 degenerate triangles dropped"));
  EXPECT_NEAR(r.volume, 1.0, kFormulaRelTol);
  EXPECT_NEAR(r.area, 6.0, kFormulaRelTol);
}

TEST(ObjectModelMemoryMeshes, OnlyDegenerateTrianglesIsAnError) {
  ExpectThrowWith<std::invalid_argument>(
      [] {
        ObjectModel::LoadMeshFromMemory("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "obj",
                                        LengthUnit::kMetre);
      },
      {"<memory>.obj", "no triangles", "1 degenerate"});
}

// Files are read in 32-bit floats: a mesh far from its file's origin is warned
// of, with the rounding, and one near it is not.
TEST(ObjectModelMemoryMeshes, FarFromTheFileOriginIsWarnedOf) {
  const auto has_rounding_warning = [](const ObjectReport& report) {
    return std::any_of(report.warnings.begin(), report.warnings.end(),
                       [](const std::string& w) { return w.find("32-bit floats") != std::string::npos; });
  };
  std::string far;
  std::string near;
  {
    std::istringstream lines(CubeObj(0.05));
    std::ostringstream shifted, slightly;
    shifted.precision(17);
    slightly.precision(17);
    std::string line;
    while (std::getline(lines, line)) {
      if (line.rfind("v ", 0) == 0) {
        std::istringstream v(line.substr(2));
        double x = 0, y = 0, z = 0;
        v >> x >> y >> z;
        shifted << "v " << x + 1e4 << " " << y << " " << z << "\n";
        slightly << "v " << x + 100.0 << " " << y << " " << z << "\n";
      } else {
        shifted << line << "\n";
        slightly << line << "\n";
      }
    }
    far = shifted.str();
    near = slightly.str();
  }
  const auto far_cube = ObjectModel::LoadMeshFromMemory(far, "obj", LengthUnit::kMetre, {100, 1});
  SCOPED_TRACE(Describe(far_cube->report()));
  EXPECT_TRUE(has_rounding_warning(far_cube->report()));
  const std::string& warning = *std::find_if(far_cube->report().warnings.begin(), far_cube->report().warnings.end(),
                                             [](const std::string& w) { return w.find("32-bit") != std::string::npos; });
  EXPECT_NE(warning.find("the file's coordinates are so far from its origin that the 32-bit floats"), std::string::npos)
      << warning;
  EXPECT_NE(warning.find("round them by up to 0.0006 m"), std::string::npos) << warning;  // 1e4 * 2^-24
  // In millimetres the same rounding, relative to the size.
  const auto far_mm = ObjectModel::LoadMeshFromMemory(far, "obj", LengthUnit::kMillimetre, {100, 1});
  EXPECT_TRUE(has_rounding_warning(far_mm->report()));
  EXPECT_FALSE(has_rounding_warning(ObjectModel::LoadMeshFromMemory(near, "obj", LengthUnit::kMetre, {100, 1})->report()));
  EXPECT_FALSE(has_rounding_warning(ObjectModel::LoadMeshFromMemory(CubeObj(0.05), "obj", LengthUnit::kMetre, {100, 1})->report()));
  // A mesh stored near its origin and placed 10 km away by a node transform has
  // precise floats (the transform is applied in double): no warning.
  const std::string placed = TetrahedronDae("Z_UP", "1", R"(
      <node id="far"><matrix>1 0 0 10000  0 1 0 0  0 0 1 0  0 0 0 1</matrix>
        <instance_geometry url="#tet"/></node>)");
  const auto placed_far = ObjectModel::LoadMeshFromMemory(placed, "dae", LengthUnit::kMetre, {100, 1});
  EXPECT_GT(placed_far->report().bbox_min_O.x(), 9999.0);
  EXPECT_FALSE(has_rounding_warning(placed_far->report())) << Describe(placed_far->report());
}

TEST(ObjectModelMemoryMeshes, PartsInSeparateMeshesAreWelded) {
  // Two OBJ groups (two assimp meshes, each with its own vertex copies) that
  // together close a cube: welding across meshes makes it watertight.
  std::string obj = CubeObj(0.5);
  const std::size_t faces = obj.find("f ");
  obj.insert(faces, "o bottom_half\n");
  const std::size_t third = obj.find("f 1 2 6 5");
  obj.insert(third, "o top_half\n");
  const auto model = ObjectModel::LoadMeshFromMemory(obj, "obj", LengthUnit::kMetre, {100, 1});
  SCOPED_TRACE(Describe(model->report()));
  EXPECT_TRUE(model->report().watertight);
  EXPECT_EQ(model->vertices().size(), 8u);
  EXPECT_NEAR(model->report().volume, 1.0, kFormulaRelTol);
}

TEST(ObjectModelMemoryMeshes, NodeTransformsAreAccumulatedAndMirroringKeepsOrientation) {
  // One tetrahedron instanced twice in a COLLADA scene: under a translated parent,
  // and under a mirroring scale (which reverses the winding).
  const std::string dae = TetrahedronDae("Y_UP", "1", R"(
      <node id="parent"><matrix>1 0 0 10  0 1 0 0  0 0 1 0  0 0 0 1</matrix>
        <node id="child"><matrix>1 0 0 0  0 1 0 5  0 0 1 0  0 0 0 1</matrix>
          <instance_geometry url="#tet"/></node>
      </node>
      <node id="mirror"><matrix>-1 0 0 -10  0 1 0 0  0 0 1 0  0 0 0 1</matrix>
        <instance_geometry url="#tet"/></node>)");
  const auto model = ObjectModel::LoadMeshFromMemory(dae, "dae", LengthUnit::kMetre, {400, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.triangles, 8);
  EXPECT_TRUE(r.watertight);
  EXPECT_FALSE(HasWarning(r, "re-wound"));
  EXPECT_FALSE(HasWarning(r, "flipped"));
  EXPECT_NEAR(r.volume, 2.0 / 6.0, kFormulaRelTol);
  EXPECT_LT((r.bbox_min_O - Eigen::Vector3d(-11, 0, 0)).norm(), 1e-12);
  EXPECT_LT((r.bbox_max_O - Eigen::Vector3d(11, 6, 1)).norm(), 1e-12);
  // Centroids of the two tetrahedra: (10.25, 5.25, 0.25) and (-10.25, 0.25, 0.25).
  EXPECT_LT((r.p_OCentroid - Eigen::Vector3d(0.0, 2.75, 0.25)).norm(), 1e-12);
  for (const SurfaceSample& s : model->samples()) {
    const Eigen::Vector3d c = s.p_OS.x() > 0 ? Eigen::Vector3d(10.25, 5.25, 0.25)
                                             : Eigen::Vector3d(-10.25, 0.25, 0.25);
    EXPECT_LT(s.n_O.dot(s.p_OS - c), 0.0);
  }
}

TEST(ObjectModelMemoryMeshes, MeshDistanceMatchesBoxPrimitive) {
  const auto mesh =
      ObjectModel::LoadMeshFromMemory(CubeObj(0.5), "obj", LengthUnit::kMetre, {10, 1});
  const auto box = ObjectModel::MakeBox({1, 1, 1});
  std::uint64_t state = 12345;
  const auto next = [&state] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) * 0x1.0p-53;
  };
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d p(3 * next() - 1.5, 3 * next() - 1.5, 3 * next() - 1.5);
    EXPECT_NEAR(mesh->CalcDistanceToSurface(p), box->CalcDistanceToSurface(p), 1e-12) << p.transpose();
  }
}

TEST(ObjectModelMemoryMeshes, SamplingIsUniformByArea) {
  // A 1 x 1 x 4 box: the four long faces hold 16/18 of the area.
  std::ostringstream obj;
  for (int i = 0; i < 8; ++i) {
    obj << "v " << ((i & 1) ? 0.5 : -0.5) << " " << ((i & 2) ? 0.5 : -0.5) << " "
        << ((i & 4) ? 2.0 : -2.0) << "\n";
  }
  obj << "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
  const int n = 20000;
  const auto model = ObjectModel::LoadMeshFromMemory(obj.str(), "obj", LengthUnit::kMetre, {n, 3});
  int ends = 0;
  for (const SurfaceSample& s : model->samples()) {
    if (std::abs(std::abs(s.p_OS.z()) - 2.0) < 1e-12 && std::abs(s.n_O.z()) == 1.0) ++ends;
    EXPECT_TRUE((s.p_OS.array().abs() <= Eigen::Array3d(0.5, 0.5, 2.0) + 1e-12).all());
  }
  const double p = 2.0 / 18.0;
  EXPECT_NEAR(static_cast<double>(ends) / n, p, 5 * std::sqrt(p * (1 - p) / n));
  // Same seed, same samples for meshes too.
  const auto again = ObjectModel::LoadMeshFromMemory(obj.str(), "obj", LengthUnit::kMetre, {n, 3});
  EXPECT_EQ(model->samples()[n - 1].p_OS, again->samples()[n - 1].p_OS);
  EXPECT_EQ(model->samples()[n - 1].triangle, again->samples()[n - 1].triangle);
}

TEST(ObjectModelMemoryMeshes, ConcurrentLoadsGiveIdenticalModels) {
  const std::string obj = CubeObj(0.5, "v 0 -0.5 -0.5\n", "f 1 2 9\n");
  std::vector<std::shared_ptr<const ObjectModel>> models(4);
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < models.size(); ++i) {
    threads.emplace_back([&, i] {
      models[i] = ObjectModel::LoadMeshFromMemory(obj, "obj", LengthUnit::kMetre, {1000, 1});
    });
  }
  for (std::thread& t : threads) t.join();
  for (const auto& m : models) {
    ASSERT_NE(m, nullptr);
    EXPECT_EQ(m->report().warnings, models[0]->report().warnings);
    EXPECT_EQ(m->samples().back().p_OS, models[0]->samples().back().p_OS);
  }
}

// ---------------------------------------------------------------------------------
// Specs and errors.

TEST(ObjectModelSpecs, PrimitiveErrorsNameTheBadPart) {
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("sphere:radius=-1"); },
                                         {"sphere", "radius=-1", "finite and > 0"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("cylinder:radius=0.3"); },
                                         {"cylinder", "missing key 'height'"});
  ExpectThrowWith<std::invalid_argument>(
      [] { ObjectModel::FromSpec("box:x=1,y=2,w=3"); },
      {"box:x=1,y=2,w=3", "unknown key 'w'", "expected x, y, z"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("sphere:radius=abc"); },
                                         {"radius='abc'", "not a number"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("sphere:radius=1,radius=2"); },
                                         {"'radius' given twice"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("box:x=1,y=2,z=inf"); },
                                         {"box", "z=inf"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("sphere:"); },
                                         {"missing key 'radius'"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("sphere:radius"); },
                                         {"'radius' is not key=value"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::MakeCylinder(0.1, 0.0); },
                                         {"cylinder", "height=0"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::MakeSphere(1.0, {-1, 1}); },
                                         {"sample count -1"});
  ExpectThrowWith<std::invalid_argument>([] { ParseLengthUnit("km"); }, {"'km'"});
}

TEST(ObjectModelSpecs, MeshSpecErrors) {
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("foo.stl:scale=km"); },
                                         {"foo.stl:scale=km", "scale=km", "'km'"});
  ExpectThrowWith<std::runtime_error>([] { ObjectModel::FromSpec("/no/such/mesh.stl"); },
                                      {"/no/such/mesh.stl"});
  ExpectThrowWith<std::runtime_error>([] { ObjectModel::FromSpec("/no/such/mesh.stl:scale=mm"); },
                                      {"'/no/such/mesh.stl'"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec(":scale=mm"); },
                                         {"empty mesh path"});
  // A mistyped primitive is named as such, not as a missing file.
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("torus:r=1"); },
                                         {"object spec 'torus:r=1'", "unknown primitive 'torus' (sphere, cylinder, box)"});
  ExpectThrowWith<std::invalid_argument>([] { ObjectModel::FromSpec("Sphere:radius=1:scale=mm"); },
                                         {"unknown primitive 'Sphere'"});
  // Paths (even with colons) stay paths.
  ExpectThrowWith<std::runtime_error>([] { ObjectModel::FromSpec("part:scale=mm"); }, {"'part'", "no such file"});
  ExpectThrowWith<std::runtime_error>([] { ObjectModel::FromSpec("/no/such:r=1"); }, {"no such file"});
}

TEST(ObjectModelSpecs, PathsMayContainColons) {
  const fs::path dir = fs::temp_directory_path() / ("graspd_obj:test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / "cube.obj";
  {
    std::ofstream out(file);
    out << CubeObj(500.0);  // a 1 m cube in millimetres
  }
  const auto in_mm = ObjectModel::FromSpec(file.string() + ":scale=mm", {10, 1}, "cube");
  EXPECT_EQ(in_mm->report().name, "cube");
  EXPECT_EQ(in_mm->report().source, file.string());
  EXPECT_NEAR(in_mm->report().volume, 1.0, kFormulaRelTol);
  const auto in_m = ObjectModel::FromSpec(file.string(), {10, 1});
  EXPECT_NEAR(in_m->report().volume, 1e9, kFormulaRelTol * 1e9);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace grasp

namespace grasp {

// ---------------------------------------------------------------------------
// Files a mesh refers to are confined to the mesh's own folder (and to nothing
// for meshes from memory): an upload must not read other files or block on one.

namespace confinement {

// One triangle whose vertex buffer is the file `uri`.
std::string TriangleGltf(const std::string& uri) {
  return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":4}]}],
    "buffers":[{"uri":")" + uri + R"(","byteLength":36}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",
                  "min":[0,0,0],"max":[1,1,0]}]})";
}

void WriteTriangleBuffer(const std::filesystem::path& path) {
  const float xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(xyz), sizeof(xyz));
}

}  // namespace confinement

TEST(ObjectModelConfinement, ReferencesStayInTheMeshFolder) {
  const std::filesystem::path base = std::filesystem::path(::testing::TempDir()) /
                                     ("confinement." + std::to_string(::getpid()));
  std::filesystem::create_directories(base / "models");
  confinement::WriteTriangleBuffer(base / "models" / "inside.bin");
  confinement::WriteTriangleBuffer(base / "outside.bin");
  std::ofstream(base / "models" / "good.gltf") << confinement::TriangleGltf("inside.bin");
  std::ofstream(base / "models" / "escape.gltf") << confinement::TriangleGltf("../outside.bin");
  std::ofstream(base / "models" / "absolute.gltf")
      << confinement::TriangleGltf((base / "outside.bin").string());

  const auto good = ObjectModel::LoadMesh((base / "models" / "good.gltf").string(), LengthUnit::kMetre);
  EXPECT_EQ(good->report().triangles, 1);
  EXPECT_THROW(ObjectModel::LoadMesh((base / "models" / "escape.gltf").string(), LengthUnit::kMetre),
               std::exception);
  EXPECT_THROW(ObjectModel::LoadMesh((base / "models" / "absolute.gltf").string(), LengthUnit::kMetre),
               std::exception);
  // From memory, not even a file beside the caller may be read.
  EXPECT_THROW(ObjectModel::LoadMeshFromMemory(confinement::TriangleGltf((base / "outside.bin").string()),
                                               "gltf", LengthUnit::kMetre),
               std::exception);
  std::filesystem::remove_all(base);
}

TEST(ObjectModelConfinement, PlyHeaderCountsMustFitTheBytes) {
  const std::string bomb =
      "ply\nformat ascii 1.0\nelement vertex 2000000000\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2000000000\nproperty list uchar int vertex_indices\n"
      "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  try {
    ObjectModel::LoadMeshFromMemory(bomb, "ply", LengthUnit::kMetre);
    FAIL() << "a PLY header declaring 2e9 vertices in " << bomb.size() << " bytes was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("PLY header declares"), std::string::npos) << e.what();
  }
  const std::string honest =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_EQ(ObjectModel::LoadMeshFromMemory(honest, "ply", LengthUnit::kMetre)->report().triangles, 1);
}

namespace truncated {

std::string ReadBytes(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(file)), {});
}

// Writes `bytes` to a fresh file NAME in the test's temporary folder.
std::string WriteTemp(const std::string& name, const std::string& bytes) {
  const std::filesystem::path path = grasp::testing::ScratchDir() / name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path.string();
}

}  // namespace truncated

// A PLY cut inside its header makes assimp 5.2's reader spin for good (in
// process: a hung graspctl; sandboxed: a parser burning its CPU limit).
TEST(ObjectModelConfinement, PlyWithoutEndHeaderIsRefusedBeforeParsing) {
  const std::string whole = truncated::ReadBytes(kModels + "PLY/cube_binary.ply");
  ASSERT_GT(whole.size(), 44u);
  const std::string cut = whole.substr(0, 44);  // "ply\nformat binary_little_endian 1.0\ncomment "
  ASSERT_TRUE(cut.ends_with("comment ")) << cut;
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(cut, "ply", LengthUnit::kMetre); },
      {"'<memory>.ply'", "PLY header is incomplete (no end_header line)"});
  const std::string path = truncated::WriteTemp("cut_cube_binary.ply", cut);
  ExpectThrowWith<std::runtime_error>([&] { ObjectModel::LoadMesh(path, LengthUnit::kMetre); },
                                      {"'" + path + "'", "PLY header is incomplete"});
  ExpectThrowWith<std::runtime_error>([&] { ReadMeshSoup(path, LengthUnit::kMetre); },
                                      {"PLY header is incomplete"});
  // "end_header" must be a line of its own, not the tail of a garbled one.
  const std::string garbled =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nxx\"end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(garbled, "ply", LengthUnit::kMetre); },
      {"PLY header is incomplete"});
  // The whole file, and a header ending in CRLF, still load.
  EXPECT_EQ(ObjectModel::LoadMeshFromMemory(whole, "ply", LengthUnit::kMetre, {10, 1})->report().triangles, 12);
  const std::string crlf =
      "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\n"
      "property float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
      "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n";
  EXPECT_EQ(ObjectModel::LoadMeshFromMemory(crlf, "ply", LengthUnit::kMetre, {10, 1})->report().triangles, 1);
}

// assimp pads a truncated ASCII PLY or OFF with copies of its last element; such
// a file is refused, naming what the header declares and what the data holds.
// The pre-parse checks read lines as assimp does: LF, CR LF and lone CR (old Mac
// files) all end a line, so complete files in any of them still load.
TEST(ObjectModelConfinement, CompleteFilesLoadWithAnyLineEnding) {
  for (const char* path : {"OFF/Cube.off", "PLY/cube.ply"}) {
    const std::string lf = truncated::ReadBytes(kModels + path);
    std::string cr = lf, crlf;
    std::replace(cr.begin(), cr.end(), '\n', '\r');
    for (const char c : lf) c == '\n' ? crlf += "\r\n" : crlf += c;
    const std::string format = std::string(path).substr(std::string(path).size() - 3);
    const int triangles = ObjectModel::LoadMeshFromMemory(lf, format, LengthUnit::kMetre)->report().triangles;
    EXPECT_GT(triangles, 0) << path;
    for (const std::string* bytes : {&cr, &crlf}) {
      EXPECT_EQ(ObjectModel::LoadMeshFromMemory(*bytes, format, LengthUnit::kMetre)->report().triangles, triangles)
          << path << (bytes == &cr ? " with CR" : " with CR LF");
    }
  }
}

TEST(ObjectModelConfinement, TruncatedAsciiPlyAndOffAreRefused) {
  const std::string ply = truncated::ReadBytes(kModels + "PLY/Wuson.ply");
  const std::string ply_cut = ply.substr(0, ply.size() * 97 / 100);
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(ply_cut, "ply", LengthUnit::kMetre); },
      {"'<memory>.ply'", "ASCII PLY is truncated", "declares 14916 elements (11184 vertex, 3732 face)",
       "but its data has"});
  const std::string ply_path = truncated::WriteTemp("Wuson97.ply", ply_cut);
  ExpectThrowWith<std::runtime_error>([&] { ObjectModel::LoadMesh(ply_path, LengthUnit::kMetre); },
                                      {"'" + ply_path + "'", "declares 14916 elements"});

  const std::string off = truncated::ReadBytes(kModels + "OFF/Wuson.off");
  const std::string off_cut = off.substr(0, off.size() * 97 / 100);
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(off_cut, "off", LengthUnit::kMetre); },
      {"'<memory>.off'", "OFF file is truncated", "declares 3205 vertices and 3732 faces (6937 lines)",
       "but its data has"});
  const std::string off_path = truncated::WriteTemp("Wuson97.off", off_cut);
  ExpectThrowWith<std::runtime_error>([&] { ObjectModel::LoadMesh(off_path, LengthUnit::kMetre); },
                                      {"'" + off_path + "'", "OFF file is truncated"});

  // Complete files load; comments and blank lines are not data.
  EXPECT_GT(ObjectModel::LoadMeshFromMemory(ply, "ply", LengthUnit::kMetre, {10, 1})->report().triangles, 0);
  EXPECT_GT(ObjectModel::LoadMeshFromMemory(off, "off", LengthUnit::kMetre, {10, 1})->report().triangles, 0);
  const std::string commented = "OFF\n# a triangle\n3 1 0\n\n0 0 0\n1 0 0\n\n0 1 0\n3 0 1 2\n";
  EXPECT_EQ(ObjectModel::LoadMeshFromMemory(commented, "off", LengthUnit::kMetre, {10, 1})->report().triangles, 1);
  ExpectThrowWith<std::runtime_error>(
      [] { ObjectModel::LoadMeshFromMemory("OFF\n3 1 0\n0 0 0\n# 1 0 0\n\n0 1 0\n3 0 1 2\n", "off",
                                           LengthUnit::kMetre); },
      {"declares 3 vertices and 1 faces (4 lines) but its data has 3 lines"});
}

namespace binary_ply {

// A closed unit cube as a binary PLY: 8 vertices (x, y, z as float), 12
// triangles (a list of int, then a uchar flag), with `count_type` (uchar, char
// or int) as the lists' length type.
std::string Cube(bool big_endian, const std::string& count_type = "uchar", int copies = 1) {
  std::string out = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face " + std::to_string(12 * copies) + "\nproperty list " + count_type +
                    " int vertex_indices\nproperty uchar flags\nend_header\n";
  const auto put = [&](const void* data, std::size_t n) {
    const char* bytes = static_cast<const char*>(data);
    for (std::size_t k = 0; k < n; ++k) out += bytes[big_endian ? n - 1 - k : k];  // the test host is little endian
  };
  for (int v = 0; v < 8; ++v) {
    for (int axis = 0; axis < 3; ++axis) {
      const float c = static_cast<float>((v >> axis) & 1);
      put(&c, sizeof c);
    }
  }
  const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                            {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (int copy = 0; copy < copies; ++copy) {
  for (const auto& face : faces) {
    if (count_type == "uchar" || count_type == "char") {
      out += '\x03';
    } else {
      const std::int32_t three = 3;
      put(&three, sizeof three);
    }
    for (const int index : face) {
      const std::int32_t i = index;
      put(&i, sizeof i);
    }
    out += '\0';  // flags
  }
  }
  return out;
}

std::size_t DataOffset(const std::string& ply) { return ply.find("end_header\n") + 11; }

}  // namespace binary_ply

// assimp reads past the end of a cut binary PLY: garbage indices then fail
// validation with a message about them (or, by chance, load). The data is
// walked before the parse, so every cut is refused, naming where it ends.
TEST(ObjectModelConfinement, TruncatedBinaryPlyIsRefused) {
  for (const bool big_endian : {false, true}) {
    for (const char* count_type : {"uchar", "int"}) {
      const std::string whole = binary_ply::Cube(big_endian, count_type);
      const std::string what = std::string(big_endian ? "big" : "little") + " endian, " + count_type + " lengths";
      EXPECT_EQ(ObjectModel::LoadMeshFromMemory(whole, "ply", LengthUnit::kMetre, {10, 1})->report().triangles, 12)
          << what;
      EXPECT_EQ(ObjectModel::LoadMeshFromMemory(whole + "trailing", "ply", LengthUnit::kMetre, {10, 1})
                    ->report()
                    .triangles,
                12)
          << what;
      for (std::size_t cut = binary_ply::DataOffset(whole); cut < whole.size(); ++cut) {
        ExpectThrowWith<std::runtime_error>(
            [&] { ObjectModel::LoadMeshFromMemory(whole.substr(0, cut), "ply", LengthUnit::kMetre); },
            {"'<memory>.ply'", "binary PLY is truncated: its header declares 20 elements (8 vertex, 12 face)"});
      }
    }
  }
  // The message says where the data ends: vertices are 12 bytes, faces 1 + 12 + 1.
  const std::string cube = binary_ply::Cube(false);
  const std::size_t data = binary_ply::DataOffset(cube);
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(cube.substr(0, data + 5 * 12 + 7), "ply", LengthUnit::kMetre); },
      {"but its data ends in vertex 5"});
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(cube.substr(0, data + 8 * 12), "ply", LengthUnit::kMetre); },
      {"but its data ends in face 0"});
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(cube.substr(0, cube.size() - 1), "ply", LengthUnit::kMetre); },
      {"but its data ends in face 11"});
  // From a file too, and on one of assimp's own models.
  const std::string path = truncated::WriteTemp("cube_cut.ply", cube.substr(0, cube.size() - 20));
  ExpectThrowWith<std::runtime_error>([&] { ObjectModel::LoadMesh(path, LengthUnit::kMetre); },
                                      {"'" + path + "'", "binary PLY is truncated", "ends in face 10"});
  const std::string model = truncated::ReadBytes(kModels + "PLY/cube_binary.ply");
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(model.substr(0, model.size() - 10), "ply", LengthUnit::kMetre); },
      {"binary PLY is truncated"});
  // A negative list length (signed char -1) cannot be read past.
  std::string negative = binary_ply::Cube(false, "char");
  negative[binary_ply::DataOffset(negative) + 8 * 12] = '\xff';
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(negative, "ply", LengthUnit::kMetre); },
      {"binary PLY is corrupt: face 0 has a negative list length"});
  // From a file, read in chunks: the walk must stop at the negative length and
  // not read on in the next chunk (it once wrote past its length buffer).
  std::string long_negative = binary_ply::Cube(false, "char", 1000);  // ~170 kB
  ASSERT_GT(long_negative.size(), std::size_t{2} << 16);  // more than two 64 KiB chunks
  long_negative[binary_ply::DataOffset(long_negative) + 8 * 12] = '\xff';
  const std::string negative_path = truncated::WriteTemp("negative.ply", long_negative);
  ExpectThrowWith<std::runtime_error>([&] { ObjectModel::LoadMesh(negative_path, LengthUnit::kMetre); },
                                      {"face 0 has a negative list length"});
  // A list length too large for any file is a cut, not an overflow to a small skip.
  std::string huge = binary_ply::Cube(false, "int");
  const std::size_t first_count = binary_ply::DataOffset(huge) + 8 * 12;
  for (std::size_t k = 0; k < 4; ++k) huge[first_count + k] = '\x7f';
  ExpectThrowWith<std::runtime_error>([&] { ObjectModel::LoadMeshFromMemory(huge, "ply", LengthUnit::kMetre); },
                                      {"binary PLY is truncated", "ends in face 0"});
}

// assimp names a mesh read from memory after its placeholder file
// ("$$$___magic___$$$.obj"): messages name "<memory>.obj" instead.
TEST(ObjectModelConfinement, MessagesAboutMeshesFromMemoryDoNotNameAssimpsPlaceholder) {
  int checked = 0;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {truncated::ReadBytes(kModels + "invalid/malformed.obj"), "obj"},
      {truncated::ReadBytes(kModels + "invalid/malformed2.obj"), "obj"},
      {"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\nendloop\nendfacet\nendsolid\n", "stl"},
      {std::string(84, '\0') + "garbage", "stl"}};
  for (const auto& [bytes, format] : cases) {
    if (bytes.empty()) continue;
    ++checked;
    try {
      const auto model = ObjectModel::LoadMeshFromMemory(bytes, format, LengthUnit::kMetre);
      for (const std::string& warning : model->report().warnings) {
        EXPECT_EQ(warning.find("$$$"), std::string::npos) << warning;
      }
    } catch (const std::exception& e) {
      const std::string message = e.what();
      EXPECT_EQ(message.find("$$$"), std::string::npos) << message;
      EXPECT_NE(message.find("<memory>"), std::string::npos) << message;
    }
  }
  EXPECT_GT(checked, 0);
}

// The spec grammar the service shares with FromSpec.
TEST(ObjectModelSpec, PrimitiveSpecsAreToldFromMeshPaths) {
  for (const char* spec : {"sphere:radius=1", "cylinder:radius=1,height=2", "box:x=1,y=1,z=1"}) {
    EXPECT_TRUE(IsPrimitiveSpec(spec)) << spec;
    EXPECT_TRUE(LooksLikePrimitiveSpec(spec)) << spec;
  }
  EXPECT_FALSE(IsPrimitiveSpec("torus:r=1"));
  EXPECT_TRUE(LooksLikePrimitiveSpec("torus:r=1"));  // mistyped: FromSpec names it unknown
  for (const char* spec : {"mesh.stl", "mesh.stl:scale=mm", "dir/mesh.obj", "1torus:r=1", "torus:r", ":x=1"}) {
    EXPECT_FALSE(IsPrimitiveSpec(spec)) << spec;
    EXPECT_FALSE(LooksLikePrimitiveSpec(spec)) << spec;
  }
}

// The split the service uses to parse a spec's mesh in its sandbox; FromSpec's
// errors come from it, so they are the same.
TEST(ObjectModelSpec, MeshSpecsSplitIntoFileAndUnit) {
  const MeshSpec plain = ParseMeshSpec("dir/mesh.stl");
  EXPECT_EQ(plain.path, "dir/mesh.stl");
  EXPECT_EQ(plain.unit, LengthUnit::kMetre);
  const MeshSpec in_mm = ParseMeshSpec("/a:b/mesh.obj:scale=mm");  // only the trailing scale is taken
  EXPECT_EQ(in_mm.path, "/a:b/mesh.obj");
  EXPECT_EQ(in_mm.unit, LengthUnit::kMillimetre);
  EXPECT_EQ(ParseMeshSpec("m.ply:scale=cm").unit, LengthUnit::kCentimetre);
  ExpectThrowWith<std::invalid_argument>([] { ParseMeshSpec("sphere:radius=1"); },
                                         {"'sphere:radius=1' is a primitive"});
  ExpectThrowWith<std::invalid_argument>([] { ParseMeshSpec("torus:r=1"); }, {"unknown primitive 'torus'"});
  ExpectThrowWith<std::invalid_argument>([] { ParseMeshSpec("m.stl:scale=km"); }, {"bad scale=km"});
  ExpectThrowWith<std::invalid_argument>([] { ParseMeshSpec(":scale=mm"); }, {"empty mesh path"});
}

// Two cubes a hand apart are not one object to grasp: said, not silently planned.
TEST(ObjectModelWarnings, SeparatePiecesAreCounted) {
  const auto one = ObjectModel::LoadMeshFromMemory(CubeObj(0.05), "obj", LengthUnit::kMetre);
  EXPECT_FALSE(HasWarning(one->report(), "separate pieces")) << AllWarnings(one->report());
  // A second cube of the same size centred at (x, y, 0) (its vertices 9..16).
  const auto two_cubes = [](double x, double y) {
    std::ostringstream second;
    for (int i = 0; i < 8; ++i) {
      second << "v " << (x + ((i & 1) ? 0.05 : -0.05)) << " " << (y + ((i & 2) ? 0.05 : -0.05)) << " "
             << ((i & 4) ? 0.05 : -0.05) << "\n";
    }
    const std::string faces = "f 9 11 12 10\nf 13 14 16 15\nf 9 10 14 13\nf 11 15 16 12\nf 9 13 15 11\nf 10 12 16 14\n";
    return ObjectModel::LoadMeshFromMemory(CubeObj(0.05, second.str(), faces), "obj", LengthUnit::kMetre);
  };
  const auto two = two_cubes(0.2, 0.0);
  EXPECT_TRUE(HasWarning(two->report(), "mesh has 2 separate pieces")) << AllWarnings(two->report());
  EXPECT_TRUE(two->report().watertight);
  EXPECT_FALSE(HasWarning(two->report(), "overlap")) << AllWarnings(two->report());  // 0.1 m apart
  // The second cube 0.06 m along x: the two interpenetrate (a trial found
  // contacts on faces buried inside another piece of such meshes).
  const auto overlapping = two_cubes(0.06, 0.0);
  EXPECT_TRUE(HasWarning(overlapping->report(),
                         "2 pieces overlap another's bounding box: where pieces interpenetrate, contacts may lie on "
                         "faces inside another piece, out of a finger's reach"))
      << AllWarnings(overlapping->report());
  // Touching along part of a face (shifted in y, so that no vertex is shared and
  // the pieces stay two) is no overlap.
  const auto touch = two_cubes(0.1, 0.03);
  EXPECT_TRUE(HasWarning(touch->report(), "mesh has 2 separate pieces")) << AllWarnings(touch->report());
  EXPECT_FALSE(HasWarning(touch->report(), "overlap")) << AllWarnings(touch->report());
}

// A file in millimetres loaded as metres makes a building-sized object.
TEST(ObjectModelWarnings, ObjectsLargerThanAnyHandSuggestAUnit) {
  const auto mm_as_m = ObjectModel::LoadMeshFromMemory(CubeObj(20.0), "obj", LengthUnit::kMetre);
  EXPECT_TRUE(HasWarning(mm_as_m->report(), "the surface reaches 34.6 m from the centroid: if the file is in "
                                            "millimetres or centimetres, give its unit (mm or cm: load --unit, plan --local --scale, graspd --models-unit)"))
      << AllWarnings(mm_as_m->report());
  const auto in_mm = ObjectModel::LoadMeshFromMemory(CubeObj(20.0), "obj", LengthUnit::kMillimetre);
  EXPECT_TRUE(in_mm->report().warnings.empty()) << AllWarnings(in_mm->report());
  // ... and a metre file given as millimetres an object smaller than any hand grasps.
  const auto m_as_mm = ObjectModel::LoadMeshFromMemory(CubeObj(0.04), "obj", LengthUnit::kMillimetre);
  EXPECT_TRUE(HasWarning(m_as_mm->report(), "the surface reaches only 6.93e-05 m from the centroid, smaller than "
                                            "any hand grasps: check the file's unit"))
      << AllWarnings(m_as_mm->report());
  const auto in_m = ObjectModel::LoadMeshFromMemory(CubeObj(0.04), "obj", LengthUnit::kMetre);
  EXPECT_TRUE(in_m->report().warnings.empty()) << AllWarnings(in_m->report());
}

// Motion capture (a skeleton, no surface): assimp would make up a bone mesh.
TEST(ObjectModelConfinement, SkeletonFormatsAreRefused) {
  for (const std::string file : {"BVH/01_01.bvh", "CSM/ThomasFechten.csm"}) {
    ExpectThrowWith<std::runtime_error>(
        [&] { ObjectModel::LoadMesh(kModels + file, LengthUnit::kMetre); },
        {"'" + kModels + file + "'", "BVH and CSM files are motion capture"});
  }
  const std::string bvh = truncated::ReadBytes(kModels + "BVH/01_01.bvh");
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(bvh, "bvh", LengthUnit::kMetre); },
      {"'<memory>.bvh'", "motion capture"});
  // Recognised by its content whatever the hint or name says.
  ExpectThrowWith<std::runtime_error>(
      [&] { ObjectModel::LoadMeshFromMemory(bvh, "obj", LengthUnit::kMetre); }, {"motion capture"});
  const std::string renamed = truncated::WriteTemp("walk.dat", bvh);
  ExpectThrowWith<std::runtime_error>([&] { ObjectModel::LoadMesh(renamed, LengthUnit::kMetre); },
                                      {"motion capture"});
}

// The formats a models folder may hold are assimp's own, less motion capture.
TEST(ObjectModelConfinement, MeshFileExtensionsAreAssimpsReaders) {
  for (const std::string ext : {"stl", ".STL", "obj", "ply", "off", "blend", "x", ".X", "ifc", "md2", "amf",
                                "3mf", "glb", "gltf", "dae", "fbx", "3ds"}) {
    EXPECT_TRUE(IsMeshFileExtension(ext)) << ext;
  }
  for (const std::string ext : {"bvh", ".BVH", "csm", "txt", "", ".", "mtl", "json", "stl.bak"}) {
    EXPECT_FALSE(IsMeshFileExtension(ext)) << ext;
  }
}

TEST(ObjectModelConfinement, ZipArchivesAreRefusedFromMemory) {
  const std::string path = "/usr/share/assimp/models/3MF/box.3mf";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not installed";
  std::ifstream file(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(file)), {});
  try {
    ObjectModel::LoadMeshFromMemory(bytes, "3mf", LengthUnit::kMetre);
    FAIL() << "a zip archive was accepted from memory";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("zip-based formats"), std::string::npos) << e.what();
  }
  // From disk the same file loads.
  EXPECT_GT(ObjectModel::LoadMesh(path, LengthUnit::kMetre)->report().triangles, 0);
}

// ---------------------------------------------------------------------------------
// The two stages of a mesh load: ReadMeshSoup (assimp) and FromMeshSoup (the rest),
// which may run in different processes.

// A unit right tetrahedron with every triangle on its own three vertices (a soup
// as an STL file gives it), outward winding.
MeshSoup TetrahedronSoup() {
  const std::vector<Eigen::Vector3d> corners = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const std::vector<Eigen::Vector3i> faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  MeshSoup soup;
  for (const Eigen::Vector3i& f : faces) {
    const int first = static_cast<int>(soup.vertices.size());
    for (int j = 0; j < 3; ++j) soup.vertices.push_back(corners[static_cast<std::size_t>(f[j])]);
    soup.triangles.emplace_back(first, first + 1, first + 2);
  }
  return soup;
}

TEST(ObjectModelSoups, ReadThenFromMeshSoupIsLoadMesh) {
  for (const char* file : {"STL/Wuson.stl", "Collada/duck.dae", "OBJ/spider.obj"}) {
    SCOPED_TRACE(file);
    const std::string path = kModels + file;
    const auto whole = ObjectModel::LoadMesh(path, LengthUnit::kCentimetre, {300, 5}, "n");
    const auto staged = ObjectModel::FromMeshSoup(ReadMeshSoup(path, LengthUnit::kCentimetre),
                                                  path, {300, 5}, "n");
    EXPECT_EQ(whole->vertices(), staged->vertices());
    EXPECT_EQ(whole->triangles(), staged->triangles());
    EXPECT_EQ(whole->report().warnings, staged->report().warnings);
    EXPECT_EQ(whole->report().area, staged->report().area);
    EXPECT_EQ(whole->report().p_OCentroid, staged->report().p_OCentroid);
    ASSERT_EQ(whole->samples().size(), staged->samples().size());
    for (std::size_t i = 0; i < whole->samples().size(); ++i) {
      EXPECT_EQ(whole->samples()[i].p_OS, staged->samples()[i].p_OS) << i;
    }
  }
}

TEST(ObjectModelSoups, SoupIsInMetresAndKeepsAssimpWarnings) {
  const MeshSoup soup = ReadMeshSoupFromMemory(CubeObj(500.0), "obj", LengthUnit::kMillimetre);
  EXPECT_EQ(soup.triangles.size(), 12u);
  ASSERT_FALSE(soup.vertices.empty());
  for (const Eigen::Vector3d& v : soup.vertices) {
    EXPECT_NEAR(v.cwiseAbs().maxCoeff(), 0.5, 0.5 * kFloatRelTol);
    EXPECT_NEAR(v.cwiseAbs().minCoeff(), 0.5, 0.5 * kFloatRelTol);
  }
  EXPECT_TRUE(soup.warnings.empty());
  const MeshSoup broken =
      ReadMeshSoup(kModels + "invalid/malformed2.obj", LengthUnit::kMetre);
  EXPECT_TRUE(std::any_of(broken.warnings.begin(), broken.warnings.end(), [](const std::string& w) {
    return Contains(w, "assimp: Obj: Ignoring empty face");
  }));
}

TEST(ObjectModelSoups, FromMeshSoupWeldsByExactPosition) {
  MeshSoup soup = TetrahedronSoup();
  soup.vertices[0].x() = -0.0;  // the same position as +0.0
  soup.vertices.push_back({5, 5, 5});  // used by no triangle: not kept
  soup.warnings = {"assimp: from the file"};
  const auto model = ObjectModel::FromMeshSoup(soup, "tet.stl", {1000, 2}, "tet");
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(model->vertices().size(), 4u);
  EXPECT_EQ(r.triangles, 4);
  EXPECT_TRUE(r.watertight);
  EXPECT_EQ(r.source, "tet.stl");
  EXPECT_EQ(r.name, "tet");
  EXPECT_NEAR(r.volume, 1.0 / 6.0, kFormulaRelTol);
  EXPECT_NEAR(r.area, 1.5 + std::sqrt(3.0) / 2.0, kFormulaRelTol);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_EQ(r.warnings.front(), "assimp: from the file");
  EXPECT_GT(FractionInsideAlongNormal(*model, 200, 1e-3), 0.99);  // inward normals
}

TEST(ObjectModelSoups, FromMeshSoupRefusesWhatACrashedOrHostileParserMightSend) {
  const auto expect_refused = [](MeshSoup soup, const std::vector<std::string>& parts,
                                 SamplingOptions sampling = {10, 1}) {
    ExpectThrowWith<std::invalid_argument>(
        [&] { ObjectModel::FromMeshSoup(std::move(soup), "up.stl", sampling); }, parts);
  };
  MeshSoup nan = TetrahedronSoup();
  nan.vertices[2].y() = std::nan("");
  expect_refused(nan, {"mesh 'up.stl': soup vertex 2 is [1, nan, 0]", "NaN or infinite"});
  MeshSoup unused_inf = TetrahedronSoup();
  unused_inf.vertices.push_back({0, 0, std::numeric_limits<double>::infinity()});
  expect_refused(unused_inf, {"soup vertex 12 is [0, 0, inf]"});
  MeshSoup past_end = TetrahedronSoup();
  past_end.triangles[3][1] = 12;
  expect_refused(past_end, {"mesh 'up.stl': soup triangle 3 indexes vertex 12 of 12"});
  MeshSoup negative = TetrahedronSoup();
  negative.triangles[0][0] = -1;
  expect_refused(negative, {"soup triangle 0 indexes vertex -1 of 12"});
  MeshSoup chatty = TetrahedronSoup();
  chatty.warnings.assign(kMaxMeshSoupWarnings + 1, "assimp: x");
  expect_refused(chatty, {"9 warnings; at most 8"});
  expect_refused(MeshSoup{}, {"mesh 'up.stl' has no triangles"});
  // One corrupt coordinate is named as such, not as the weld it would cause.
  MeshSoup far = TetrahedronSoup();
  far.vertices[far.triangles[1][2]].z() = 1.2e12;
  expect_refused(far, {"mesh 'up.stl': its vertices span 1.2e+12 m", "more than the 2e+06 m",
                       "a corrupt coordinate, or the wrong length unit?"});
  expect_refused(TetrahedronSoup(), {"up.stl: sample count -3"}, {-3, 1});
}

// ---------------------------------------------------------------------------------
// Welding within a tolerance (copies of a vertex that differ by rounding) and
// faces written twice.
namespace weld {

using Triangle = std::array<Eigen::Vector3d, 3>;

// An ASCII STL of `faces` (each on its own three vertices, as STL always is),
// written to round trip.
std::string StlText(const std::vector<Triangle>& faces) {
  std::ostringstream o;
  o.precision(17);
  o << "solid t\n";
  for (const Triangle& f : faces) {
    o << " facet normal 0 0 0\n  outer loop\n";
    for (const Eigen::Vector3d& v : f) o << "   vertex " << v.x() << " " << v.y() << " " << v.z() << "\n";
    o << "  endloop\n endfacet\n";
  }
  o << "endsolid t\n";
  return o.str();
}

// A right prism over the triangle (0,0), (a,0), (0,b), from z = 0 to z = h, with
// outward winding: 8 triangles, 6 corners, the corner (0,0,h) on two zero
// coordinates. Volume a b h / 2, centroid (a/3, b/3, h/2).
constexpr double kPrismA = 0.06, kPrismB = 0.05, kPrismH = 0.04;
std::vector<Triangle> Prism() {
  const Eigen::Vector3d p0(0, 0, 0), p1(kPrismA, 0, 0), p2(0, kPrismB, 0);
  const Eigen::Vector3d q0(0, 0, kPrismH), q1(kPrismA, 0, kPrismH), q2(0, kPrismB, kPrismH);
  return {{p0, p2, p1}, {q0, q1, q2},                  // bottom (facing -z), top
          {p0, p1, q1}, {p0, q1, q0},                  // y = 0
          {p1, p2, q2}, {p1, q2, q1},                  // hypotenuse
          {p2, p0, q0}, {p2, q0, q2}};                 // x = 0
}
constexpr double kPrismVolume = 0.5 * kPrismA * kPrismB * kPrismH;
const Eigen::Vector3d kPrismCentroid(kPrismA / 3, kPrismB / 3, kPrismH / 2);

// The prism with one copy of the corner (0, 0, h) (the one in the x = 0 face's
// second triangle) moved by `dx` along x.
std::string PrismWithSeam(double dx) {
  std::vector<Triangle> faces = Prism();
  faces[7][1].x() += dx;
  return StlText(faces);
}

double PrismDiagonal() { return Eigen::Vector3d(kPrismA, kPrismB, kPrismH).norm(); }

TEST(ObjectModelWeld, SeamPerturbedByRoundingNearZeroIsWelded) {
  // 1e-12 of the size, on a zero coordinate: the ULP test of assimp's join and an
  // exact weld both keep it apart; the load must not then call the prism open.
  constexpr double kSeamRel = 1e-12;
  const auto model = ObjectModel::LoadMeshFromMemory(PrismWithSeam(kSeamRel * PrismDiagonal()),
                                                     "stl", LengthUnit::kMetre, {500, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_TRUE(r.watertight);
  EXPECT_TRUE(r.manifold);
  EXPECT_EQ(r.triangles, 8);
  EXPECT_EQ(model->vertices().size(), 6u);
  EXPECT_EQ(r.centroid_kind, "volume");
  EXPECT_NEAR(r.volume, kPrismVolume, kFloatRelTol * kPrismVolume);
  EXPECT_LT((r.p_OCentroid - kPrismCentroid).norm(), kFloatRelTol * PrismDiagonal());
  EXPECT_TRUE(HasWarning(r, "1 vertices within"));
  EXPECT_TRUE(HasWarning(r, "m of another merged into it (rounding)"));
  EXPECT_FALSE(HasWarning(r, "open"));
  // The kept copy is the first one, exactly (0, 0, h) as the file wrote it first.
  const auto corner = std::find_if(model->vertices().begin(), model->vertices().end(),
                                   [](const Eigen::Vector3d& v) {
                                     return v.x() < 0.5 * kPrismA && v.y() < 0.5 * kPrismB &&
                                            v.z() > 0.5 * kPrismH;
                                   });
  ASSERT_NE(corner, model->vertices().end());
  EXPECT_EQ(corner->x(), 0.0);
  EXPECT_EQ(corner->y(), 0.0);
  // A closed prism without the perturbation gives the same report.
  const auto exact = ObjectModel::LoadMeshFromMemory(StlText(Prism()), "stl", LengthUnit::kMetre,
                                                     {500, 1});
  EXPECT_TRUE(exact->report().warnings.empty());
  EXPECT_NEAR(r.volume, exact->report().volume, kFormulaRelTol * kPrismVolume);
  EXPECT_LT((r.p_OCentroid - exact->report().p_OCentroid).norm(), kFormulaRelTol * PrismDiagonal());
}

TEST(ObjectModelWeld, VerticesFartherThanTheToleranceStayDistinct) {
  // 1e-7 of the size is 100 times the weld tolerance: a real gap, kept open.
  constexpr double kGapRel = 1e-7;
  const auto model = ObjectModel::LoadMeshFromMemory(PrismWithSeam(kGapRel * PrismDiagonal()),
                                                     "stl", LengthUnit::kMetre, {100, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_FALSE(r.watertight);
  EXPECT_EQ(model->vertices().size(), 7u);
  EXPECT_EQ(r.centroid_kind, "area");
  EXPECT_EQ(r.volume, 0.0);
  EXPECT_TRUE(HasWarning(r, "mesh is open (not watertight): 4 boundary edges"));
  EXPECT_FALSE(HasWarning(r, "merged"));
}

TEST(ObjectModelWeld, TrigonometricSeamOfACylinderIsClosed) {
  // A 32-gon prism whose closing column is computed at angle 2 pi, where sin is
  // -2.4e-16, not 0: its own copy of each seam vertex, as generators write them.
  constexpr int kSides = 32;
  constexpr double kRadius = 0.03, kHalfHeight = 0.05;
  std::ostringstream obj;
  obj.precision(17);
  for (int k = 0; k <= kSides; ++k) {
    const double phi = 2.0 * kPi * k / kSides;
    for (double z : {-kHalfHeight, kHalfHeight}) {
      obj << "v " << kRadius * std::cos(phi) << " " << kRadius * std::sin(phi) << " " << z << "\n";
    }
  }
  const int bottom_centre = 2 * (kSides + 1) + 1, top_centre = bottom_centre + 1;  // 1-based
  obj << "v 0 0 " << -kHalfHeight << "\nv 0 0 " << kHalfHeight << "\n";
  for (int k = 0; k < kSides; ++k) {
    const int b0 = 2 * k + 1, t0 = b0 + 1, b1 = b0 + 2, t1 = b0 + 3;
    obj << "f " << b0 << " " << b1 << " " << t1 << "\nf " << b0 << " " << t1 << " " << t0 << "\n";
    obj << "f " << bottom_centre << " " << b1 << " " << b0 << "\n";
    obj << "f " << top_centre << " " << t0 << " " << t1 << "\n";
  }
  ASSERT_NE(std::sin(2.0 * kPi), 0.0);  // else this tests nothing
  const auto model = ObjectModel::LoadMeshFromMemory(obj.str(), "obj", LengthUnit::kMetre, {500, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_TRUE(r.watertight);
  EXPECT_EQ(r.centroid_kind, "volume");
  EXPECT_EQ(model->vertices().size(), static_cast<std::size_t>(2 * kSides + 2));
  EXPECT_TRUE(HasWarning(r, "2 vertices within"));
  const double volume = 0.5 * kSides * kRadius * kRadius * std::sin(2.0 * kPi / kSides) *
                        2.0 * kHalfHeight;
  EXPECT_NEAR(r.volume, volume, kFloatRelTol * volume);
  EXPECT_LT(r.p_OCentroid.norm(), kFloatRelTol * kRadius);
}

// A brute-force reference of MergeNearVertices: each vertex in order goes to the
// nearest earlier kept vertex within `tolerance` (the earliest on a tie), or is kept.
std::vector<int> ReferenceMerge(const std::vector<Eigen::Vector3d>& v, double tolerance) {
  std::vector<int> to(v.size(), -1);
  std::vector<std::size_t> kept;
  for (std::size_t i = 0; i < v.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < kept.size(); ++k) {
      const double d = (v[kept[k]] - v[i]).squaredNorm();
      if (d <= tolerance * tolerance && d < best) {
        best = d;
        to[i] = static_cast<int>(k);
      }
    }
    if (to[i] < 0) {
      to[i] = static_cast<int>(kept.size());
      kept.push_back(i);
    }
  }
  return to;
}

TEST(ObjectModelWeld, MergeNearVerticesMatchesBruteForce) {
  // Clusters of points at fractions of the tolerance from a centre, across grid
  // cell faces, mixed with points 1.5 to 3 tolerances away that must stay apart.
  constexpr double kRelTol = 1e-9;
  constexpr std::uint64_t kSeed = 7;
  std::uint64_t state = kSeed;
  const auto uniform = [&state] {  // splitmix64: the same stream everywhere
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
  };
  std::vector<Eigen::Vector3d> points = {{0, 0, 0}, {1, 1, 1}};
  const double tolerance = kRelTol * std::sqrt(3.0);  // about: clusters may poke out
  for (int c = 0; c < 300; ++c) {
    const Eigen::Vector3d centre(uniform(), uniform(), uniform());
    const int members = 1 + static_cast<int>(uniform() * 5);
    for (int m = 0; m < members; ++m) {
      const Eigen::Vector3d dir =
          Eigen::Vector3d(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5).normalized();
      const double r = (uniform() < 0.5 ? 0.9 * uniform() : 1.5 + 1.5 * uniform()) * tolerance;
      points.push_back(centre + r * dir);
    }
  }
  std::vector<Eigen::Vector3d> merged = points;
  std::vector<Eigen::Vector3i> triangles;
  for (int i = 0; i + 2 < static_cast<int>(points.size()); i += 3) triangles.emplace_back(i, i + 1, i + 2);
  const std::vector<Eigen::Vector3i> before = triangles;
  const internal::VertexMerge result = internal::MergeNearVertices(&merged, &triangles, kRelTol);
  EXPECT_NEAR(result.tolerance, tolerance, 1e-6 * tolerance);
  const std::vector<int> reference = ReferenceMerge(points, result.tolerance);
  const int kept = *std::max_element(reference.begin(), reference.end()) + 1;
  ASSERT_EQ(merged.size(), static_cast<std::size_t>(kept));
  EXPECT_EQ(result.merged, static_cast<std::int64_t>(points.size()) - kept);
  EXPECT_GT(result.merged, 100);  // the clusters did merge (224 of 899 with this seed)
  EXPECT_GT(kept, 500);           // the far points did not
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    for (int j = 0; j < 3; ++j) {
      const int original = before[t][j];
      EXPECT_EQ(triangles[t][j], reference[static_cast<std::size_t>(original)]) << t << " " << j;
    }
  }
  // Kept vertices are pairwise farther apart than the tolerance.
  for (std::size_t a = 0; a < merged.size(); ++a) {
    for (std::size_t b = a + 1; b < merged.size(); ++b) {
      ASSERT_GT((merged[a] - merged[b]).norm(), result.tolerance) << a << " " << b;
    }
  }
}

TEST(ObjectModelWeld, NothingIsMergedForAPointOrAnOverflowingBox) {
  constexpr double kRelTol = 1e-9;
  std::vector<Eigen::Vector3d> same = {{1, 2, 3}, {1, 2, 3}};
  std::vector<Eigen::Vector3i> none;
  EXPECT_EQ(internal::MergeNearVertices(&same, &none, kRelTol).merged, 0);
  EXPECT_EQ(same.size(), 2u);
  const double huge = 0.9 * std::numeric_limits<double>::max();
  std::vector<Eigen::Vector3d> far = {{-huge, 0, 0}, {huge, 0, 0}, {huge, 1, 0}};
  EXPECT_EQ(internal::MergeNearVertices(&far, &none, kRelTol).merged, 0);
  EXPECT_EQ(far.size(), 3u);
}

// The cube of CubeObj(0.5) moved to `offset`, as outward triangles.
std::vector<Triangle> CubeTriangles(const Eigen::Vector3d& offset) {
  const auto corner = [&](int i) -> Eigen::Vector3d {
    return Eigen::Vector3d((i & 1) ? 0.5 : -0.5, (i & 2) ? 0.5 : -0.5, (i & 4) ? 0.5 : -0.5) + offset;
  };
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  std::vector<Triangle> out;
  for (const auto& q : quads) {
    out.push_back({corner(q[0]), corner(q[1]), corner(q[2])});
    out.push_back({corner(q[0]), corner(q[2]), corner(q[3])});
  }
  return out;
}

TEST(ObjectModelWeld, DuplicatedFacesAreDroppedInEitherWinding) {
  const Eigen::Vector3d offset(0.3, -0.2, 0.1);  // off the origin: the centroid must follow
  const std::vector<Triangle> cube = CubeTriangles(offset);
  const auto reference = ObjectModel::LoadMeshFromMemory(StlText(cube), "stl", LengthUnit::kMetre, {200, 1});
  ASSERT_TRUE(reference->report().watertight);
  ASSERT_NEAR(reference->report().volume, 1.0, kFloatRelTol);
  enum class Copy { kSame, kReversed, kReversedFirst };
  for (Copy copy : {Copy::kSame, Copy::kReversed, Copy::kReversedFirst}) {
    SCOPED_TRACE(static_cast<int>(copy));
    std::vector<Triangle> doubled;
    for (std::size_t t = 0; t < cube.size(); ++t) {
      const Triangle& f = cube[t];
      const Triangle reversed{f[0], f[2], f[1]};
      if (copy == Copy::kSame) {
        doubled.insert(doubled.end(), {f, f});
      } else if (copy == Copy::kReversed || t % 2 == 0) {
        doubled.insert(doubled.end(), {f, reversed});
      } else {
        doubled.insert(doubled.end(), {reversed, f});  // the first copy is the wrong way round
      }
    }
    const auto model = ObjectModel::LoadMeshFromMemory(StlText(doubled), "stl", LengthUnit::kMetre, {200, 1});
    const ObjectReport& r = model->report();
    SCOPED_TRACE(Describe(r));
    EXPECT_EQ(r.triangles, 12);
    EXPECT_TRUE(r.watertight);
    EXPECT_TRUE(r.manifold);
    EXPECT_EQ(r.centroid_kind, "volume");
    EXPECT_TRUE(HasWarning(r, "12 duplicate triangles dropped (the same three vertices as another)"));
    EXPECT_FALSE(HasWarning(r, "non-manifold"));
    EXPECT_NEAR(r.area, 6.0, kFloatRelTol * 6.0);
    EXPECT_NEAR(r.area, reference->report().area, kFormulaRelTol * 6.0);
    EXPECT_NEAR(r.volume, reference->report().volume, kFormulaRelTol);
    EXPECT_LT((r.p_OCentroid - offset).norm(), kFloatRelTol);
    EXPECT_GT(FractionInsideAlongNormal(*model, 200, 1e-3), 0.99);  // inward normals
  }
}

TEST(ObjectModelWeld, DuplicatesInASoupAreDroppedAfterTheWeld) {
  // Copies named by other soup vertices at the same positions: duplicates only
  // once welded.
  MeshSoup soup = TetrahedronSoup();
  const MeshSoup copy = TetrahedronSoup();
  const int base = static_cast<int>(soup.vertices.size());
  soup.vertices.insert(soup.vertices.end(), copy.vertices.begin(), copy.vertices.end());
  for (const Eigen::Vector3i& t : copy.triangles) soup.triangles.emplace_back(base + t[0], base + t[2], base + t[1]);
  const auto model = ObjectModel::FromMeshSoup(soup, "tet.stl", {100, 1});
  const ObjectReport& r = model->report();
  SCOPED_TRACE(Describe(r));
  EXPECT_EQ(r.triangles, 4);
  EXPECT_TRUE(r.watertight);
  EXPECT_TRUE(HasWarning(r, "4 duplicate triangles dropped"));
  EXPECT_NEAR(r.volume, 1.0 / 6.0, kFormulaRelTol);
  EXPECT_NEAR(r.area, 1.5 + std::sqrt(3.0) / 2.0, kFormulaRelTol);
}

}  // namespace weld

}  // namespace grasp
