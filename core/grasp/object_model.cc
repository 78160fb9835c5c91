#include "grasp/object_model.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <charconv>
#include <cmath>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <unordered_map>
#include <utility>

#include <assimp/DefaultIOSystem.h>
#include <assimp/DefaultLogger.hpp>
#include <assimp/Importer.hpp>
#include <assimp/MemoryIOWrapper.h>
#include <assimp/Logger.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Geometry>

#include "grasp/internal/error_format.h"
#include "grasp/mesh_geometry.h"

namespace grasp {
namespace {

// A triangle is degenerate when twice its area is below this fraction of its
// longest edge squared, i.e. its height is ~1e-12 of its length: its normal is
// then noise.
constexpr double kDegenerateRelArea = 1e-12;
// Vertices closer than this fraction of the mesh's bounding-box diagonal are one
// vertex. Copies of a vertex that differ only by rounding (a seam at sin(2 pi) ~
// -2e-16 written instead of 0, sums of node transforms) are ~1e-16 of the size
// apart, which no exact weld (ours, or assimp's, whose ULP test fails near a zero
// coordinate) merges: the mesh would be reported open. 1e-9 is 1e6 times above
// double rounding, yet 100 times below float resolution at the mesh's own scale
// (6e-8), so no two vertices a float file places apart at coordinates of its size
// are merged, and nothing is lost that a hand could feel (1 nm on a 1 m object).
constexpr double kWeldRelTolerance = 1e-9;
// A "closed" mesh whose enclosed volume is below this fraction of its bounding-box
// diagonal cubed (a doubly covered sheet, say) has no usable volume centroid.
constexpr double kMinRelVolume = 1e-12;
// Larger than any hand grasps: most likely a file in mm or cm loaded as metres.
constexpr double kLargeObjectWarningLength = 10.0;
// ... and one smaller than any hand grasps, most likely a metre file given as
// millimetres (a 7 cm mug became 72 um).
constexpr double kSmallObjectWarningLength = 0.005;
// What the pre-parse checks read of a file's start: a PLY header (with its
// comments) must end within it.
constexpr std::size_t kHeadBytes = 64 * 1024;
// assimp messages copied into a report, at most (a broken file can log thousands).
constexpr std::size_t kMaxAssimpMessages = kMaxMeshSoupWarnings;

using internal::FormatVector;
using internal::FormatNumber;


void CheckDimension(double value, const char* primitive, const char* key) {
  if (!std::isfinite(value) || !(value > 0.0)) {
    throw std::invalid_argument(std::string(primitive) + ": " + key + "=" + FormatNumber(value) +
                                " is not finite and > 0");
  }
}

// An object's characteristic length (its surface's farthest distance from the
// centroid) must lie in [kMinObjectSize, kMaxObjectSize]: beyond, every plan on
// it would be refused (contacts past kMaxCoordinate) or its torques lost in
// rounding, so the load is refused instead, naming the likely cause.
void CheckObjectSize(double length, const std::string& source) {
  if (length >= kMinObjectSize && length <= kMaxObjectSize) return;
  throw std::invalid_argument("object '" + source + "': its surface reaches " + FormatNumber(length) +
                              " m from its centroid, outside the " + FormatNumber(kMinObjectSize) + " to " +
                              FormatNumber(kMaxObjectSize) + " m that planning accepts (is the length unit right?)");
}

// ---------------------------------------------------------------------------------
// assimp log capture. assimp logs through one process-wide logger; ours forwards
// warnings and errors to a per-thread sink so that concurrent loads each collect
// their own messages for the report.
thread_local std::vector<std::string>* t_assimp_messages = nullptr;

// assimp names a mesh read from memory after its own placeholder file
// ("$$$___magic___$$$.stl"); messages say "<memory>.stl", as ours do.
std::string WithoutMemoryFileName(std::string text) {
  const std::string magic = AI_MEMORYIO_MAGIC_FILENAME;
  for (std::size_t at = text.find(magic); at != std::string::npos; at = text.find(magic, at)) {
    text.replace(at, magic.size(), "<memory>");
  }
  return text;
}

class CapturingLogger final : public Assimp::Logger {
 public:
  CapturingLogger() : Assimp::Logger(Assimp::Logger::NORMAL) {}
  bool attachStream(Assimp::LogStream* stream, unsigned int) override {
    delete stream;  // we own streams passed to us; we write to none
    return false;
  }
  bool detachStream(Assimp::LogStream*, unsigned int) override { return false; }

 private:
  void OnDebug(const char*) override {}
  void OnVerboseDebug(const char*) override {}
  void OnInfo(const char*) override {}
  void OnWarn(const char* message) override { Keep(message); }
  void OnError(const char* message) override { Keep(message); }
  static void Keep(const char* message) {
    std::vector<std::string>* sink = t_assimp_messages;
    if (sink == nullptr || sink->size() >= kMaxAssimpMessages) return;
    std::string text = WithoutMemoryFileName(std::string("assimp: ") + message);
    while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
    if (std::find(sink->begin(), sink->end(), text) == sink->end()) sink->push_back(text);
  }
};

void InstallAssimpLogger() {
  static std::once_flag once;
  std::call_once(once, [] {
    // Respect a logger the application installed itself.
    if (Assimp::DefaultLogger::isNullLogger()) Assimp::DefaultLogger::set(new CapturingLogger());
  });
}

class ScopedAssimpCapture {
 public:
  explicit ScopedAssimpCapture(std::vector<std::string>* sink) : previous_(t_assimp_messages) {
    InstallAssimpLogger();
    t_assimp_messages = sink;
  }
  ~ScopedAssimpCapture() { t_assimp_messages = previous_; }
  ScopedAssimpCapture(const ScopedAssimpCapture&) = delete;
  ScopedAssimpCapture& operator=(const ScopedAssimpCapture&) = delete;

 private:
  std::vector<std::string>* previous_;
};

void ConfigureImporter(Assimp::Importer* importer) {
  importer->SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                               aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // Without normals, UVs and colours, JoinIdenticalVertices welds by position.
  importer->SetPropertyInteger(
      AI_CONFIG_PP_RVC_FLAGS,
      aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS | aiComponent_COLORS |
          aiComponent_TEXCOORDS | aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
          aiComponent_TEXTURES | aiComponent_LIGHTS | aiComponent_CAMERAS);
  // The object frame is the file's own coordinates: assimp would otherwise turn
  // a Z_UP COLLADA file (Blender's and most ROS meshes) to Y up.
  importer->SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, true);
}

// Files a mesh refers to (glTF buffers, OBJ material libraries, ...) are opened
// through this: only regular files inside `root` (the mesh file's own folder) are
// readable, and nothing at all for meshes from memory. Without it an uploaded
// mesh could make the loader read any file, or block forever on a FIFO.
class ConfinedIOSystem : public Assimp::DefaultIOSystem {
 public:
  explicit ConfinedIOSystem(std::filesystem::path root) : root_(std::move(root)) {}

  bool Exists(const char* file) const override {
    return Allowed(file) && Assimp::DefaultIOSystem::Exists(file);
  }
  Assimp::IOStream* Open(const char* file, const char* mode = "rb") override {
    if (mode == nullptr || std::string_view(mode).find_first_of("wa+") != std::string_view::npos) {
      return nullptr;
    }
    return Allowed(file) ? Assimp::DefaultIOSystem::Open(file, mode) : nullptr;
  }

 private:
  bool Allowed(const char* file) const {
    if (root_.empty() || file == nullptr) return false;
    std::error_code error;
    const std::filesystem::path path = std::filesystem::weakly_canonical(file, error);
    if (error || !std::filesystem::is_regular_file(path, error)) return false;
    const std::filesystem::path relative = path.lexically_relative(root_);
    return !relative.empty() && *relative.begin() != "..";
  }

  std::filesystem::path root_;  // canonical; empty: nothing may be opened
};

// ValidateDataStructure runs first and rejects malformed scenes (faces without
// indices, out-of-range indices) that would otherwise trip assertions inside
// assimp's later steps. No FixInfacingNormals: orientation is ours.
constexpr unsigned kImportFlags = aiProcess_ValidateDataStructure | aiProcess_RemoveComponent |
                                  aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                  aiProcess_SortByPType;

// assimp's PLY reader likewise reserves for the header's element counts: a
// 250-byte file declaring 2e9 vertices costs tens of GB. Refuse such headers.
// A header without its end_header line (a file cut short, or garbled) makes
// assimp 5.2's reader spin without end, so it is refused too. Returns the
// header's element counts, and the offset of the data when the data is ASCII.
struct PlyProperty {
  int size{0};        // bytes of a scalar, or of each list item
  int count_size{0};  // bytes of a list's length; 0 for a scalar
  bool count_signed{false};
};

struct PlyElement {
  std::string name;
  std::uint64_t count{0};
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  bool ascii{false};
  bool big_endian{false};
  bool known_types{true};  // every property's type is one the format defines
  std::size_t data_offset{0};
  std::vector<PlyElement> elements;
};

// Bytes of a PLY scalar type, 0 if it is not one; *is_signed for its sign.
int PlyTypeSize(std::string_view type, bool* is_signed) {
  *is_signed = type == "char" || type == "int8" || type == "short" || type == "int16" || type == "int" ||
               type == "int32";
  if (type == "char" || type == "int8" || type == "uchar" || type == "uint8") return 1;
  if (type == "short" || type == "int16" || type == "ushort" || type == "uint16") return 2;
  if (type == "int" || type == "int32" || type == "uint" || type == "uint32" || type == "float" ||
      type == "float32") {
    return 4;
  }
  if (type == "double" || type == "float64") return 8;
  return 0;
}

// The whitespace-separated words of a header line.
std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t at = 0;
  while (at < line.size()) {
    while (at < line.size() && std::isspace(static_cast<unsigned char>(line[at]))) ++at;
    const std::size_t begin = at;
    while (at < line.size() && !std::isspace(static_cast<unsigned char>(line[at]))) ++at;
    if (at > begin) words.push_back(line.substr(begin, at - begin));
  }
  return words;
}

std::string_view TrimLine(std::string_view line) {
  while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.remove_suffix(1);
  while (!line.empty() && std::isspace(static_cast<unsigned char>(line.front()))) line.remove_prefix(1);
  return line;
}

// Where the line starting at `at` ends: at an LF, a CR LF or a lone CR (old Mac
// files, which assimp reads); npos if it does not end within `text`.
std::size_t LineEnd(std::string_view text, std::size_t at) { return text.find_first_of("\r\n", at); }
// The start of the line after the line end at `end`.
std::size_t AfterLineEnd(std::string_view text, std::size_t end) {
  return text[end] == '\r' && end + 1 < text.size() && text[end + 1] == '\n' ? end + 2 : end + 1;
}

std::optional<PlyHeader> CheckPlyHeader(std::string_view head, std::uintmax_t total_bytes,
                                        const std::string& source) {
  if (!head.starts_with("ply")) return std::nullopt;
  PlyHeader header;
  std::uint64_t declared = 0;
  std::size_t at = 0;
  bool complete = false;
  while (at < head.size()) {
    const std::size_t newline = LineEnd(head, at);
    if (newline == std::string_view::npos) break;  // a last line without its end is not complete
    const std::string_view line = TrimLine(head.substr(at, newline - at));
    at = AfterLineEnd(head, newline);
    if (line == "end_header") {
      complete = true;
      break;
    }
    if (line.starts_with("format ")) {
      const std::string_view format = TrimLine(line.substr(7));
      header.ascii = format.starts_with("ascii");
      header.big_endian = format.starts_with("binary_big_endian");
    }
    if (line.starts_with("property ")) {
      const std::vector<std::string_view> words = SplitWords(line);
      PlyProperty property;
      bool item_signed = false;
      if (words.size() >= 5 && words[1] == "list") {
        property.count_size = PlyTypeSize(words[2], &property.count_signed);
        property.size = PlyTypeSize(words[3], &item_signed);
        // A list's length must be an integer type; else assimp says what it makes of it.
        const bool integer_count = words[2] != "float" && words[2] != "float32" && words[2] != "double" &&
                                   words[2] != "float64";
        if (property.count_size == 0 || !integer_count) property.size = 0;
      } else if (words.size() >= 3) {
        property.size = PlyTypeSize(words[1], &item_signed);
      }
      if (property.size == 0 || header.elements.empty()) {
        header.known_types = false;
      } else {
        header.elements.back().properties.push_back(property);
      }
      continue;
    }
    if (!line.starts_with("element ")) continue;
    const std::size_t last_space = line.find_last_of(' ');
    const std::string_view digits = line.substr(last_space + 1);
    std::uint64_t count = 0;
    const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), count);
    if (ec != std::errc() || ptr != digits.data() + digits.size()) {
      header.known_types = false;  // its properties would be taken for another element's
      continue;
    }
    declared += count;
    if (declared > total_bytes) {
      throw std::runtime_error("cannot load mesh '" + source + "': PLY header declares " +
                               std::to_string(declared) + " or more elements, more than its " +
                               std::to_string(total_bytes) + " bytes can hold");
    }
    header.elements.push_back(
        PlyElement{std::string(TrimLine(line.substr(8, last_space - std::min<std::size_t>(8, last_space)))), count, {}});
  }
  if (!complete) {
    throw std::runtime_error(
        "cannot load mesh '" + source + "': PLY header is incomplete (no end_header line" +
        (head.size() < total_bytes ? " in its first " + std::to_string(head.size()) + " bytes" : std::string()) +
        ")");
  }
  header.data_offset = at;
  return header;
}

// The header of an ASCII OFF file: its vertex and face counts, and the offset of
// the first data line.
struct OffHeader {
  std::uint64_t vertices{0};
  std::uint64_t faces{0};
  std::size_t data_offset{0};
};

// assimp's OFF reader trusts the header's counts and allocates for them before
// reading a face, so a corrupt header stalls the load for minutes on tens of GB.
// Counts larger than the byte count cannot be honest: refuse them up front.
std::optional<OffHeader> CheckOffHeader(std::string_view head, std::uintmax_t total_bytes,
                                        const std::string& source) {
  std::size_t at = 0;
  const auto next_token = [&]() -> std::string_view {
    while (at < head.size()) {
      const char c = head[at];
      if (c == '#') {
        while (at < head.size() && head[at] != '\n') ++at;
      } else if (std::isspace(static_cast<unsigned char>(c))) {
        ++at;
      } else {
        break;
      }
    }
    const std::size_t begin = at;
    while (at < head.size() && !std::isspace(static_cast<unsigned char>(head[at])) &&
           head[at] != '#') {
      ++at;
    }
    return head.substr(begin, at - begin);
  };
  const std::string_view magic = next_token();
  if (magic.size() < 3 || magic.size() > 8 || !magic.ends_with("OFF")) return std::nullopt;
  std::array<std::uint64_t, 2> counts{};
  for (std::uint64_t& count : counts) {
    const std::string_view token = next_token();
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), count);
    if (token.empty() || ec != std::errc() || ptr != token.data() + token.size()) return std::nullopt;
  }
  if (counts[0] > total_bytes || counts[1] > total_bytes) {
    throw std::runtime_error("cannot load mesh '" + source + "': OFF header declares " +
                             std::to_string(counts[0]) + " vertices and " +
                             std::to_string(counts[1]) + " faces, more than its " +
                             std::to_string(total_bytes) + " bytes can hold");
  }
  // The data starts on the line after the counts (an edge count may close theirs).
  const std::size_t newline = LineEnd(head, at);
  OffHeader header;
  header.vertices = counts[0];
  header.faces = counts[1];
  header.data_offset = newline == std::string_view::npos ? head.size() : AfterLineEnd(head, newline);
  return header;
}

// Data lines of a text mesh: lines that are neither blank nor (for OFF) comments.
class DataLineCounter {
 public:
  explicit DataLineCounter(bool hash_comments) : hash_comments_(hash_comments) {}
  void Add(std::string_view text) {
    for (const char c : text) {
      // Lines end in LF, CR LF or a lone CR (old Mac files, which assimp reads).
      const bool lf_after_cr = c == '\n' && after_cr_;
      after_cr_ = c == '\r';
      if (c == '\r' || (c == '\n' && !lf_after_cr)) {
        EndLine();
      } else if (!seen_ && !std::isspace(static_cast<unsigned char>(c))) {
        seen_ = true;
        comment_ = hash_comments_ && c == '#';
      }
    }
  }
  std::uint64_t Finish() {
    EndLine();
    return lines_;
  }

 private:
  void EndLine() {
    if (seen_ && !comment_) ++lines_;
    seen_ = false;
    comment_ = false;
  }
  bool hash_comments_;
  bool after_cr_{false};
  bool seen_{false};
  bool comment_{false};
  std::uint64_t lines_{0};
};

// What the pre-parse checks need of a mesh's bytes: its head, its size, and its
// data from an offset on (read again for a file, so a large file is not held).
struct MeshBytes {
  std::string_view head;
  std::uintmax_t size{0};
  // Feeds the data from `offset` on to `sink`, in chunks.
  std::function<void(std::size_t offset, const std::function<void(std::string_view)>& sink)> read_from;
};

// Walks the data of a binary PLY element by element (list lengths read as it
// goes), to tell where the data ends if it ends before the header's elements do.
class BinaryPlyWalker {
 public:
  explicit BinaryPlyWalker(const PlyHeader& header) : header_(header) { Settle(); }

  void Add(std::string_view chunk) {
    if (negative_) return;  // nothing after it can be walked
    std::size_t at = 0;
    while (at < chunk.size() && !complete()) {
      if (skip_ > 0) {
        const std::uint64_t n = std::min<std::uint64_t>(skip_, chunk.size() - at);
        skip_ -= n;
        at += static_cast<std::size_t>(n);
        continue;
      }
      const PlyProperty& property = Current();
      if (property.count_size == 0) {
        skip_ = static_cast<std::uint64_t>(property.size);
        Next();
        continue;
      }
      count_bytes_[static_cast<std::size_t>(have_++)] = static_cast<unsigned char>(chunk[at++]);
      if (have_ == property.count_size) {
        const std::int64_t length = DecodeCount(property);
        if (length < 0) {
          negative_ = true;
          return;
        }
        have_ = 0;
        // A length whose bytes overflow cannot be in any file: never satisfied.
        if (__builtin_mul_overflow(static_cast<std::uint64_t>(length), static_cast<std::uint64_t>(property.size),
                                   &skip_)) {
          skip_ = std::numeric_limits<std::uint64_t>::max();
        }
        Next();
      }
    }
  }

  // All elements read (their last bytes too).
  bool complete() const { return element_ >= header_.elements.size() && skip_ == 0 && !negative_; }
  bool negative() const { return negative_; }
  // Where the data ended: the element being read, its instance and its count.
  const PlyElement& element() const { return header_.elements[std::min(element_, header_.elements.size() - 1)]; }
  std::uint64_t instance() const { return instance_; }

 private:
  const PlyProperty& Current() const { return header_.elements[element_].properties[property_]; }

  // Past elements that are read in full or hold no bytes.
  void Settle() {
    while (element_ < header_.elements.size() &&
           (instance_ >= header_.elements[element_].count || header_.elements[element_].properties.empty())) {
      ++element_;
      instance_ = 0;
    }
  }

  void Next() {
    if (++property_ < header_.elements[element_].properties.size()) return;
    property_ = 0;
    ++instance_;
    Settle();
  }

  std::int64_t DecodeCount(const PlyProperty& property) const {
    std::uint64_t value = 0;
    const int n = property.count_size;
    for (int k = 0; k < n; ++k) {
      const int byte = header_.big_endian ? k : n - 1 - k;
      value = (value << 8) | count_bytes_[static_cast<std::size_t>(byte)];
    }
    if (property.count_signed && n < 8 && (value >> (8 * n - 1)) != 0) return -1;
    return static_cast<std::int64_t>(value);
  }

  const PlyHeader& header_;
  std::size_t element_{0};
  std::uint64_t instance_{0};
  std::size_t property_{0};
  std::uint64_t skip_{0};  // bytes still to pass of the property begun
  std::array<unsigned char, 8> count_bytes_{};
  int have_{0};  // bytes of a list length read so far
  bool negative_{false};
};

// assimp fills a truncated ASCII PLY or OFF file's missing elements with copies
// of the last one it read (1,460 copies of a face, say), which then loads as a
// mesh that is not the file's. Every element of those formats is one line, so a
// file with fewer data lines than its header declares elements is cut short. A
// binary PLY is walked element by element instead.
void CheckMeshComplete(const MeshBytes& bytes, const std::string& source) {
  if (const std::optional<PlyHeader> ply = CheckPlyHeader(bytes.head, bytes.size, source)) {
    std::uint64_t declared = 0;
    std::string parts;
    for (const PlyElement& element : ply->elements) {
      declared += element.count;
      parts += (parts.empty() ? "" : ", ") + std::to_string(element.count) + " " + element.name;
    }
    if (!ply->ascii) {
      // A cut binary PLY loads as garbage (indices read past the end), or fails
      // with a message about the garbage rather than the cut.
      if (!ply->known_types || ply->elements.empty()) return;  // assimp says what it makes of it
      BinaryPlyWalker walker(*ply);
      bytes.read_from(ply->data_offset, [&walker](std::string_view chunk) { walker.Add(chunk); });
      if (walker.negative()) {
        throw std::runtime_error("cannot load mesh '" + source + "': binary PLY is corrupt: " +
                                 walker.element().name + " " + std::to_string(walker.instance()) +
                                 " has a negative list length");
      }
      if (!walker.complete()) {
        throw std::runtime_error("cannot load mesh '" + source + "': binary PLY is truncated: its header declares " +
                                 std::to_string(declared) + " elements (" + parts + ") but its data ends in " +
                                 walker.element().name + " " + std::to_string(walker.instance()));
      }
      return;
    }
    DataLineCounter counter(/*hash_comments=*/false);
    bytes.read_from(ply->data_offset, [&counter](std::string_view chunk) { counter.Add(chunk); });
    const std::uint64_t found = counter.Finish();
    if (found < declared) {
      throw std::runtime_error("cannot load mesh '" + source + "': ASCII PLY is truncated: its header declares " +
                               std::to_string(declared) + " elements (" + parts + ") but its data has " +
                               std::to_string(found) + " lines");
    }
    return;
  }
  if (const std::optional<OffHeader> off = CheckOffHeader(bytes.head, bytes.size, source)) {
    DataLineCounter counter(/*hash_comments=*/true);
    bytes.read_from(off->data_offset, [&counter](std::string_view chunk) { counter.Add(chunk); });
    const std::uint64_t found = counter.Finish();
    if (found < off->vertices + off->faces) {
      throw std::runtime_error("cannot load mesh '" + source + "': OFF file is truncated: its header declares " +
                               std::to_string(off->vertices) + " vertices and " + std::to_string(off->faces) +
                               " faces (" + std::to_string(off->vertices + off->faces) +
                               " lines) but its data has " + std::to_string(found) + " lines");
    }
  }
}

// Motion-capture formats assimp reads as a skeleton, for which it makes up a
// bone-display mesh: there is no surface to grasp.
bool IsSkeletonFormat(std::string extension) {
  if (!extension.empty() && extension.front() == '.') extension.erase(0, 1);
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension == "bvh" || extension == "csm";
}

// The same formats recognised by their first token, whatever the name says.
bool LooksLikeSkeleton(std::string_view head) {
  while (!head.empty() && std::isspace(static_cast<unsigned char>(head.front()))) head.remove_prefix(1);
  return head.starts_with("HIERARCHY") || head.starts_with("$Filename");
}

void CheckNotSkeleton(const std::string& extension, std::string_view head, const std::string& source) {
  if (IsSkeletonFormat(extension) || LooksLikeSkeleton(head)) {
    throw std::runtime_error("cannot load mesh '" + source +
                             "': BVH and CSM files are motion capture (a skeleton without a surface), "
                             "not objects to grasp");
  }
}

// ---------------------------------------------------------------------------------
// Gathering the scene: triangles of every mesh instance, node transforms applied.
// Vertices are welded later, by FromMeshSoup, so that a soup from another process
// goes through the same checks and the same weld.

struct PositionHash {
  std::size_t operator()(const std::array<double, 3>& p) const {
    std::uint64_t h = 0x9e3779b97f4a7c15ULL;
    for (double c : p) {
      std::uint64_t bits;
      std::memcpy(&bits, &c, sizeof bits);
      h ^= bits + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
    }
    return static_cast<std::size_t>(h);
  }
};

struct GatheredMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
  internal::VertexMerge merge;  // what the tolerance weld merged
};

Eigen::Matrix4d ToEigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d out;
  out << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3,
      m.d4;
  return out;
}

// Each mesh instance contributes the vertices its triangles use, in order of first
// use; so welding in triangle order numbers vertices as a weld during the walk would.
// Returns a bound of the rounding of the file's own (float) coordinates, carried
// into frame O, metres.
double GatherScene(const aiScene& scene, double scale, const std::string& source, MeshSoup* out) {
  double coordinate_rounding = 0.0;
  std::vector<int> local_to_soup;
  std::size_t total_faces = 0;
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) total_faces += scene.mMeshes[m]->mNumFaces;
  out->triangles.reserve(total_faces);

  // Iterative walk: deep node chains must not overflow the stack.
  std::vector<std::pair<const aiNode*, Eigen::Matrix4d>> stack;
  if (scene.mRootNode != nullptr) stack.emplace_back(scene.mRootNode, Eigen::Matrix4d::Identity());
  while (!stack.empty()) {
    const aiNode* node = stack.back().first;
    const Eigen::Matrix4d X_parent = stack.back().second;
    stack.pop_back();
    const Eigen::Matrix4d X_ON = X_parent * ToEigen(node->mTransformation);
    if (!X_ON.allFinite()) {
      throw std::invalid_argument("mesh '" + source + "': node '" + node->mName.C_Str() +
                                  "' has a NaN or infinite transform");
    }
    for (unsigned c = 0; c < node->mNumChildren; ++c) stack.emplace_back(node->mChildren[c], X_ON);
    const Eigen::Matrix3d R = X_ON.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = X_ON.topRightCorner<3, 1>();
    // A file coordinate c is known to c * epsilon / 2; R spreads that by at most its
    // largest row sum. (The node transform is applied in double: a translation
    // that places a mesh far away rounds nothing but itself.)
    const double rounding_per_unit =
        scale * R.cwiseAbs().rowwise().sum().maxCoeff() * 0.5 * std::numeric_limits<ai_real>::epsilon();
    // A mirroring transform reverses the winding; undo that so the file's winding
    // keeps its meaning.
    const bool mirrored = R.determinant() < 0.0;
    for (unsigned k = 0; k < node->mNumMeshes; ++k) {
      const unsigned mesh_index = node->mMeshes[k];
      if (mesh_index >= scene.mNumMeshes) continue;  // validated by assimp already
      const aiMesh& mesh = *scene.mMeshes[mesh_index];
      local_to_soup.assign(mesh.mNumVertices, -1);
      for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
        const aiFace& face = mesh.mFaces[f];
        if (face.mNumIndices != 3) continue;  // points and lines are not surfaces
        Eigen::Vector3i tri;
        for (int j = 0; j < 3; ++j) {
          const unsigned v = face.mIndices[j];
          if (v >= mesh.mNumVertices) {
            throw std::runtime_error("mesh '" + source + "': face " + std::to_string(f) +
                                     " of mesh " + std::to_string(mesh_index) +
                                     " indexes vertex " + std::to_string(v) + " of " +
                                     std::to_string(mesh.mNumVertices));
          }
          if (local_to_soup[v] < 0) {
            const aiVector3D& a = mesh.mVertices[v];
            const Eigen::Vector3d p_file(a.x, a.y, a.z);
            if (!p_file.allFinite()) {
              throw std::invalid_argument(
                  "mesh '" + source + "': vertex " + std::to_string(v) + " of mesh " +
                  std::to_string(mesh_index) + " ('" + mesh.mName.C_Str() + "') is " +
                  FormatVector(p_file) + ", a NaN or infinite coordinate");
            }
            const Eigen::Vector3d p_O = scale * (R * p_file + t);
            if (!p_O.allFinite()) {
              throw std::invalid_argument("mesh '" + source + "': vertex " + std::to_string(v) +
                                          " of mesh " + std::to_string(mesh_index) +
                                          " overflows after its node transform");
            }
            if (out->vertices.size() >= static_cast<std::size_t>(std::numeric_limits<int>::max())) {
              throw std::runtime_error("mesh '" + source + "' has more than " +
                                       std::to_string(std::numeric_limits<int>::max()) +
                                       " vertex instances");
            }
            local_to_soup[v] = static_cast<int>(out->vertices.size());
            out->vertices.push_back(p_O);
            coordinate_rounding = std::max(coordinate_rounding, rounding_per_unit * p_file.cwiseAbs().maxCoeff());
          }
          tri[j] = local_to_soup[v];
        }
        if (mirrored) std::swap(tri[1], tri[2]);
        out->triangles.push_back(tri);
      }
    }
  }
  return coordinate_rounding;
}

// Checks an untrusted soup and welds its vertices: by exact position first (in
// order of first use by a triangle, which drops vertices no triangle uses), then
// those within kWeldRelTolerance of the size (rounding), in that order.
GatheredMesh WeldSoup(MeshSoup* soup, const std::string& source) {
  constexpr std::size_t kMaxCount = static_cast<std::size_t>(std::numeric_limits<int>::max());
  if (soup->vertices.size() > kMaxCount || soup->triangles.size() > kMaxCount) {
    throw std::invalid_argument("mesh '" + source + "': " + std::to_string(soup->vertices.size()) +
                                " vertices and " + std::to_string(soup->triangles.size()) +
                                " triangles; at most " + std::to_string(kMaxCount) + " of each");
  }
  if (soup->warnings.size() > kMaxMeshSoupWarnings) {
    throw std::invalid_argument("mesh '" + source + "': " + std::to_string(soup->warnings.size()) +
                                " warnings; at most " + std::to_string(kMaxMeshSoupWarnings));
  }
  for (std::size_t i = 0; i < soup->vertices.size(); ++i) {
    if (!soup->vertices[i].allFinite()) {
      throw std::invalid_argument("mesh '" + source + "': soup vertex " + std::to_string(i) +
                                  " is " + FormatVector(soup->vertices[i]) +
                                  ", a NaN or infinite coordinate");
    }
  }
  const int vertex_count = static_cast<int>(soup->vertices.size());
  for (std::size_t t = 0; t < soup->triangles.size(); ++t) {
    for (int j = 0; j < 3; ++j) {
      const int v = soup->triangles[t][j];
      if (v < 0 || v >= vertex_count) {
        throw std::invalid_argument("mesh '" + source + "': soup triangle " + std::to_string(t) +
                                    " indexes vertex " + std::to_string(v) + " of " +
                                    std::to_string(vertex_count));
      }
    }
  }
  GatheredMesh out;
  std::unordered_map<std::array<double, 3>, int, PositionHash> index_of;
  index_of.reserve(soup->triangles.size());
  std::vector<int> soup_to_welded(soup->vertices.size(), -1);
  out.triangles = std::move(soup->triangles);
  for (Eigen::Vector3i& tri : out.triangles) {
    for (int j = 0; j < 3; ++j) {
      int& welded = soup_to_welded[static_cast<std::size_t>(tri[j])];
      if (welded < 0) {
        Eigen::Vector3d p_O = soup->vertices[static_cast<std::size_t>(tri[j])];
        for (int d = 0; d < 3; ++d) p_O[d] += 0.0;  // -0.0 -> +0.0 for the weld key
        const std::array<double, 3> key{p_O.x(), p_O.y(), p_O.z()};
        auto [it, inserted] = index_of.try_emplace(key, static_cast<int>(out.vertices.size()));
        if (inserted) out.vertices.push_back(p_O);
        welded = it->second;
      }
      tri[j] = welded;
    }
  }
  soup->vertices.clear();
  soup->vertices.shrink_to_fit();
  // Checked before the weld, whose tolerance follows the size: one corrupt
  // coordinate (a bit flipped in an exponent) made it weld the whole mesh away,
  // and the refusal spoke of degenerate triangles and a 1.2e12 m weld.
  if (const Eigen::AlignedBox3d box = internal::CalcBoundingBox(out.vertices);
      !box.isEmpty() && box.sizes().maxCoeff() > 2.0 * kMaxObjectSize) {
    throw std::invalid_argument("mesh '" + source + "': its vertices span " + FormatNumber(box.sizes().maxCoeff()) +
                                  " m (from " + FormatVector(box.min()) + " to " + FormatVector(box.max()) +
                                  "), more than the " +
                                  FormatNumber(2.0 * kMaxObjectSize) +
                                  " m across any object that planning accepts (a corrupt coordinate, or the "
                                  "wrong length unit?); refused even where only degenerate triangles reach that "
                                  "far, as welding at that scale would merge the rest away");
  }
  out.merge = internal::MergeNearVertices(&out.vertices, &out.triangles, kWeldRelTolerance);
  return out;
}

// ---------------------------------------------------------------------------------
// splitmix64-seeded xoshiro256**: fixed output on every platform and library.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    for (std::uint64_t& s : state_) s = SplitMix64(&seed);
  }
  std::uint64_t Next() {
    const std::uint64_t result = Rotl(state_[1] * 5, 7) * 9;
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = Rotl(state_[3], 45);
    return result;
  }
  /// Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }

 private:
  static std::uint64_t SplitMix64(std::uint64_t* x) {
    std::uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  static std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::array<std::uint64_t, 4> state_{};
};

std::string JoinWarnings(const std::vector<std::string>& warnings) {
  std::string out;
  for (const std::string& w : warnings) out += (out.empty() ? "" : "; ") + w;
  return out;
}

// Parses "key=value,key=value" of a primitive spec into a map, rejecting unknown
// and repeated keys and values that are not numbers.
std::map<std::string, double> ParsePrimitiveParams(const std::string& spec,
                                                   const std::string& primitive,
                                                   const std::string& params,
                                                   const std::vector<std::string>& keys) {
  std::string expected;
  for (const std::string& k : keys) expected += (expected.empty() ? "" : ", ") + k;
  const std::string where = "object spec '" + spec + "': " + primitive;
  std::map<std::string, double> values;
  std::size_t begin = 0;
  while (begin <= params.size()) {
    std::size_t end = params.find(',', begin);
    if (end == std::string::npos) end = params.size();
    const std::string item = params.substr(begin, end - begin);
    begin = end + 1;
    if (item.empty()) {
      if (end == params.size() && params.empty()) break;
      throw std::invalid_argument(where + ": empty parameter (expected " + expected + ")");
    }
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos) {
      throw std::invalid_argument(where + ": parameter '" + item + "' is not key=value");
    }
    const std::string key = item.substr(0, eq);
    const std::string text = item.substr(eq + 1);
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
      throw std::invalid_argument(where + ": unknown key '" + key + "' (expected " + expected +
                                  ")");
    }
    if (values.count(key) != 0) {
      throw std::invalid_argument(where + ": key '" + key + "' given twice");
    }
    double value = 0.0;
    const char* first = text.data();
    const char* last = text.data() + text.size();
    const auto [ptr, ec] = std::from_chars(first, last, value);
    if (text.empty() || ec != std::errc() || ptr != last) {
      throw std::invalid_argument(where + ": " + key + "='" + text + "' is not a number");
    }
    values[key] = value;
  }
  for (const std::string& k : keys) {
    if (values.count(k) == 0) {
      throw std::invalid_argument(where + ": missing key '" + k + "' (expected " + expected +
                                  ")");
    }
  }
  return values;
}

// A word as a primitive's name would be: a letter, then letters, digits or '_'.
bool IsPrimitiveName(const std::string& word) {
  if (word.empty() || !std::isalpha(static_cast<unsigned char>(word.front()))) return false;
  return std::all_of(word.begin(), word.end(),
                     [](unsigned char c) { return std::isalnum(c) != 0 || c == '_'; });
}

}  // namespace

bool IsPrimitiveSpec(const std::string& spec) {
  return spec.rfind("sphere:", 0) == 0 || spec.rfind("cylinder:", 0) == 0 || spec.rfind("box:", 0) == 0;
}

bool LooksLikePrimitiveSpec(const std::string& spec) {
  const std::size_t colon = spec.find(':');
  if (colon == std::string::npos || spec.compare(colon, 7, ":scale=") == 0) return false;
  return IsPrimitiveName(spec.substr(0, colon)) && spec.find('=', colon) != std::string::npos;
}

// ---------------------------------------------------------------------------------
LengthUnit ParseLengthUnit(const std::string& text) {
  if (text == "m") return LengthUnit::kMetre;
  if (text == "cm") return LengthUnit::kCentimetre;
  if (text == "mm") return LengthUnit::kMillimetre;
  throw std::invalid_argument("length unit '" + text + "' is not one of m, cm, mm");
}

double MetresPer(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::kMetre:
      return 1.0;
    case LengthUnit::kCentimetre:
      return 0.01;
    case LengthUnit::kMillimetre:
      return 0.001;
  }
  throw std::invalid_argument("length unit " + std::to_string(static_cast<int>(unit)) +
                              " is not a LengthUnit");
}

namespace internal {

struct ObjectModelBuilder {
  static std::shared_ptr<ObjectModel> New() {
    return std::shared_ptr<ObjectModel>(new ObjectModel());
  }

  // Builds a mesh model from gathered triangles: drops degenerates, analyses the
  // topology, orients, derives the report and samples.
  static std::shared_ptr<const ObjectModel> FromGathered(GatheredMesh gathered,
                                                         const std::string& source,
                                                         const std::string& name,
                                                         const SamplingOptions& sampling,
                                                         std::vector<std::string> warnings) {
    auto model = New();
    model->shape_ = ObjectModel::Shape::kMesh;
    ObjectReport& report = model->report_;
    report.source = source;
    report.name = name.empty() ? source : name;
    report.kind = "mesh";
    report.warnings = std::move(warnings);

    MeshAnalysis analysis = AnalyseMesh(&gathered.vertices, &gathered.triangles,
                                        kDegenerateRelArea);
    report.degenerate_triangles_dropped = analysis.degenerate_dropped;
    if (gathered.merge.merged > 0) {
      // Two digits: the tolerance is a derived bound, not a value the user gave.
      char tolerance[32];
      std::snprintf(tolerance, sizeof tolerance, "%.2g", gathered.merge.tolerance);
      report.warnings.push_back(std::to_string(gathered.merge.merged) + " vertices within " +
                                tolerance + " m of another merged into it (rounding)");
    }
    if (gathered.triangles.empty()) {
      std::string message = "mesh '" + source + "' has no triangles";
      if (analysis.degenerate_dropped > 0) {
        message += " (" + std::to_string(analysis.degenerate_dropped) +
                   " degenerate triangles dropped)";
      }
      if (!report.warnings.empty()) message += "; " + JoinWarnings(report.warnings);
      throw std::invalid_argument(message);
    }
    report.triangles = static_cast<std::int64_t>(gathered.triangles.size());
    // Watertight: every edge has exactly two triangles. Manifold is checked per edge.
    report.watertight = analysis.boundary_edges == 0 && analysis.nonmanifold_edges == 0;
    report.manifold = analysis.nonmanifold_edges == 0;
    report.area = analysis.area;
    report.bbox_min_O = analysis.bbox_min_O;
    report.bbox_max_O = analysis.bbox_max_O;
    const double diagonal = (analysis.bbox_max_O - analysis.bbox_min_O).norm();
    bool closed = report.watertight && report.manifold && analysis.orientation_conflicts == 0;
    if (closed && !(analysis.volume > kMinRelVolume * diagonal * diagonal * diagonal)) {
      closed = false;
      report.warnings.push_back("closed mesh encloses no volume; using the area centroid");
    }

    if (analysis.degenerate_dropped > 0) {
      report.warnings.push_back(std::to_string(analysis.degenerate_dropped) +
                                " degenerate triangles dropped");
    }
    if (analysis.duplicate_dropped > 0) {
      report.warnings.push_back(std::to_string(analysis.duplicate_dropped) +
                                " duplicate triangles dropped (the same three vertices as another)");
    }
    if (analysis.boundary_edges > 0) {
      report.warnings.push_back("mesh is open (not watertight): " +
                                std::to_string(analysis.boundary_edges) +
                                " boundary edges; volume 0, area centroid");
    }
    if (!report.manifold) {
      report.warnings.push_back("mesh is non-manifold: " +
                                std::to_string(analysis.nonmanifold_edges) +
                                " edges shared by more than two triangles");
    }
    if (analysis.orientation_conflicts > 0) {
      report.warnings.push_back("mesh is not orientable: " +
                                std::to_string(analysis.orientation_conflicts) +
                                " edges with conflicting winding");
    }
    if (analysis.rewound_triangles > 0) {
      report.warnings.push_back(std::to_string(analysis.rewound_triangles) +
                                " triangles wound against their neighbours; re-wound");
    }
    if (analysis.flipped) {
      report.warnings.push_back("winding was inward-facing; flipped");
    }
    if (analysis.components > 1) {
      // Two cubes a hand apart would get a "grasp" with fingers on both.
      report.warnings.push_back("mesh has " + std::to_string(analysis.components) +
                                " separate pieces (no shared vertex between them); they are planned as one "
                                "rigid body, centroid and L of the whole");
    }
    if (analysis.overlapping_components > 0) {
      // Overlapping parts (a molecule's atoms, a CAD assembly's bodies): faces
      // buried inside another part are sampled as surface like any other.
      report.warnings.push_back((analysis.overlapping_components_capped ? "at least " : "") +
                                std::to_string(analysis.overlapping_components) +
                                " pieces overlap another's bounding box: where pieces interpenetrate, contacts "
                                "may lie on faces inside another piece, out of a finger's reach");
    }
    if (closed) {
      report.volume = analysis.volume;
      report.centroid_kind = "volume";
      report.p_OCentroid = analysis.p_OVolumeCentroid;
    } else {
      report.volume = 0.0;
      report.centroid_kind = "area";
      report.p_OCentroid = analysis.p_OAreaCentroid;
    }
    double max_distance = 0.0;
    for (const Eigen::Vector3d& v : gathered.vertices) {
      max_distance = std::max(max_distance, (v - report.p_OCentroid).norm());
    }
    // The farthest surface point from any point is a vertex (distance is convex).
    report.characteristic_length = max_distance;
    CheckObjectSize(max_distance, source);
    char length[32];
    std::snprintf(length, sizeof length, "%.3g", max_distance);
    if (max_distance > kLargeObjectWarningLength) {
      report.warnings.push_back(std::string("the surface reaches ") + length +
                                " m from the centroid: if the file is in millimetres or centimetres, give "
                                "its unit (mm or cm: load --unit, plan --local --scale, graspd --models-unit)");
    }
    if (max_distance < kSmallObjectWarningLength) {
      report.warnings.push_back(std::string("the surface reaches only ") + length +
                                " m from the centroid, smaller than any hand grasps: check the file's unit "
                                "(a metre file given as mm or cm shrinks 1000 or 100 times)");
    }

    model->vertices_ = std::move(gathered.vertices);
    model->triangles_ = std::move(gathered.triangles);
    SampleMesh(model.get(), sampling);
    return model;
  }

  static void SampleMesh(ObjectModel* model, const SamplingOptions& sampling) {
    const std::vector<Eigen::Vector3d>& v = model->vertices_;
    const std::vector<Eigen::Vector3i>& tris = model->triangles_;
    std::vector<double> cumulative(tris.size());
    std::vector<Eigen::Vector3d> normals(tris.size());
    double total = 0.0;
    for (std::size_t t = 0; t < tris.size(); ++t) {
      const Eigen::Vector3d cross =
          (v[tris[t][1]] - v[tris[t][0]]).cross(v[tris[t][2]] - v[tris[t][0]]);
      const double twice_area = cross.norm();
      assert(twice_area > 0.0);  // degenerate triangles were dropped
      normals[t] = cross / twice_area;
      total += 0.5 * twice_area;
      cumulative[t] = total;
    }
    Rng rng(sampling.seed);
    model->samples_.resize(static_cast<std::size_t>(sampling.count));
    for (SurfaceSample& s : model->samples_) {
      const double target = rng.Uniform() * total;
      std::size_t t = static_cast<std::size_t>(
          std::upper_bound(cumulative.begin(), cumulative.end(), target) - cumulative.begin());
      t = std::min(t, tris.size() - 1);
      // Uniform in the triangle: the sqrt makes the density flat in area.
      const double r1 = std::sqrt(rng.Uniform());
      const double r2 = rng.Uniform();
      s.p_OS = (1.0 - r1) * v[tris[t][0]] + (r1 * (1.0 - r2)) * v[tris[t][1]] +
               (r1 * r2) * v[tris[t][2]];
      s.n_O = normals[t];
      s.triangle = static_cast<std::int32_t>(t);
    }
  }

  static std::shared_ptr<const ObjectModel> FromSoup(MeshSoup soup, const std::string& source,
                                                     const SamplingOptions& sampling,
                                                     const std::string& name) {
    CheckSamplingOptions(sampling, source);
    GatheredMesh gathered = WeldSoup(&soup, source);
    return FromGathered(std::move(gathered), source, name, sampling, std::move(soup.warnings));
  }
};

}  // namespace internal

namespace {

// Mesh files are read in 32-bit floats (assimp's ai_real): a mesh far from its
// file's origin comes in rounded (a 14 cm mug 10 km out, by 0.6 mm, normals by
// degrees). Warned of once the rounding passes this fraction of its size.
constexpr double kFloatRoundingWarningFraction = 1e-3;

std::optional<std::string> DescribeFloatRounding(const std::vector<Eigen::Vector3d>& vertices, double rounding) {
  if (vertices.empty()) return std::nullopt;
  Eigen::Vector3d lo = vertices.front(), hi = vertices.front();
  for (const Eigen::Vector3d& v : vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const double size = (hi - lo).norm();
  // (A soup of one point has no size; it is refused later for having no triangles.)
  if (!(size > 0.0) || !(rounding > kFloatRoundingWarningFraction * size)) return std::nullopt;
  char text[320];
  std::snprintf(text, sizeof text,
                "the file's coordinates are so far from its origin that the 32-bit floats meshes are read in "
                "round them by up to %.2g m (%.2g%% of the object's %.3g m size): its shape and normals are "
                "that coarse; give the file an origin near the object",
                rounding, 100.0 * rounding / size, size);
  return std::string(text);
}

MeshSoup SoupFromScene(Assimp::Importer* importer, const aiScene* scene, const std::string& source,
                       LengthUnit unit, std::vector<std::string> messages) {
  if (scene == nullptr) {
    std::string message =
        "cannot load mesh '" + source + "': assimp: " + WithoutMemoryFileName(importer->GetErrorString());
    throw std::runtime_error(message);
  }
  if ((scene->mFlags & AI_SCENE_FLAGS_VALIDATION_WARNING) != 0 && messages.empty()) {
    messages.push_back("assimp: the scene has validation warnings");
  }
  MeshSoup soup;
  const double coordinate_rounding = GatherScene(*scene, MetresPer(unit), source, &soup);
  importer->FreeScene();
  soup.warnings = std::move(messages);
  const std::optional<std::string> rounding = DescribeFloatRounding(soup.vertices, coordinate_rounding);
  if (rounding) {
    // More telling than assimp's last message, where the list is full.
    if (soup.warnings.size() >= kMaxMeshSoupWarnings) soup.warnings.pop_back();
    soup.warnings.push_back(*rounding);
  }
  return soup;
}

}  // namespace

// ---------------------------------------------------------------------------------
bool IsMeshFileExtension(const std::string& extension) {
  // assimp's list, read once: an Importer registers every reader when built.
  static const std::set<std::string> kSupported = [] {
    std::set<std::string> out;
    Assimp::Importer importer;
    std::string list;  // "*.3ds;*.obj;..."
    importer.GetExtensionList(list);
    std::size_t at = 0;
    while (at < list.size()) {
      std::size_t end = list.find(';', at);
      if (end == std::string::npos) end = list.size();
      std::string item = list.substr(at, end - at);
      at = end + 1;
      while (!item.empty() && (item.front() == '*' || item.front() == '.')) item.erase(0, 1);
      std::transform(item.begin(), item.end(), item.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (!item.empty()) out.insert(item);
    }
    return out;
  }();
  std::string ext = extension;
  if (!ext.empty() && ext.front() == '.') ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return !ext.empty() && !IsSkeletonFormat(ext) && kSupported.count(ext) != 0;
}

std::string MemoryMeshSource(const std::string& format_hint) { return "<memory>." + format_hint; }

void CheckSamplingOptions(const SamplingOptions& sampling, const std::string& source) {
  if (sampling.count < 0 || sampling.count > kMaxSurfaceSamples) {
    throw std::invalid_argument(source + ": sample count " + std::to_string(sampling.count) +
                                " is not in 0.." + std::to_string(kMaxSurfaceSamples));
  }
}

MeshSoup ReadMeshSoup(const std::string& path, LengthUnit unit) {
  std::error_code error;
  const std::filesystem::file_status status = std::filesystem::status(path, error);
  if (!std::filesystem::exists(status)) {
    throw std::runtime_error("cannot load mesh '" + path + "': no such file");
  }
  if (!std::filesystem::is_regular_file(status)) {
    throw std::runtime_error("cannot load mesh '" + path + "': not a regular file");
  }
  {
    std::ifstream in(path, std::ios::binary);
    std::string head(kHeadBytes, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
    CheckNotSkeleton(std::filesystem::path(path).extension().string(), head, path);
    MeshBytes bytes;
    bytes.head = head;
    bytes.size = std::filesystem::file_size(path, error);
    bytes.read_from = [&path](std::size_t offset, const std::function<void(std::string_view)>& sink) {
      std::ifstream data(path, std::ios::binary);
      data.seekg(static_cast<std::streamoff>(offset));
      std::string chunk(kHeadBytes, '\0');
      while (data) {
        data.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
        sink(std::string_view(chunk.data(), static_cast<std::size_t>(data.gcount())));
      }
    };
    CheckMeshComplete(bytes, path);
  }
  std::vector<std::string> messages;
  Assimp::Importer importer;
  ConfigureImporter(&importer);
  importer.SetIOHandler(new ConfinedIOSystem(
      std::filesystem::weakly_canonical(std::filesystem::absolute(path), error).parent_path()));
  const aiScene* scene = nullptr;
  {
    ScopedAssimpCapture capture(&messages);
    scene = importer.ReadFile(path, kImportFlags);
  }
  return SoupFromScene(&importer, scene, path, unit, std::move(messages));
}

MeshSoup ReadMeshSoupFromMemory(const std::string& bytes, const std::string& format_hint,
                                LengthUnit unit) {
  const std::string source = MemoryMeshSource(format_hint);
  if (bytes.empty()) {
    throw std::runtime_error("cannot load mesh '" + source + "': no bytes");
  }
  const std::string_view all(bytes);
  CheckNotSkeleton(format_hint, all.substr(0, kHeadBytes), source);
  MeshBytes checked;
  checked.head = all.substr(0, kHeadBytes);
  checked.size = bytes.size();
  checked.read_from = [all](std::size_t offset, const std::function<void(std::string_view)>& sink) {
    sink(all.substr(std::min(offset, all.size())));
  };
  CheckMeshComplete(checked, source);
  // A zip archive (3MF, AMF, ZAE) can expand a few hundred KB into GB while it is
  // parsed, with no size to check first; bytes from a request are not trusted so.
  if (std::string_view(bytes).starts_with(std::string_view("PK\x03\x04", 4))) {
    throw std::runtime_error("cannot load mesh '" + source +
                             "': zip-based formats (3MF, AMF, ZAE) are not accepted from memory, "
                             "since their expansion cannot be bounded; load the file from disk");
  }
  std::vector<std::string> messages;
  Assimp::Importer importer;
  ConfigureImporter(&importer);
  importer.SetIOHandler(new ConfinedIOSystem({}));  // a mesh from memory refers to nothing
  const aiScene* scene = nullptr;
  {
    ScopedAssimpCapture capture(&messages);
    scene = importer.ReadFileFromMemory(bytes.data(), bytes.size(), kImportFlags,
                                        format_hint.c_str());
  }
  return SoupFromScene(&importer, scene, source, unit, std::move(messages));
}

std::shared_ptr<const ObjectModel> ObjectModel::FromMeshSoup(MeshSoup soup,
                                                             const std::string& source,
                                                             const SamplingOptions& sampling,
                                                             const std::string& name) {
  return internal::ObjectModelBuilder::FromSoup(std::move(soup), source, sampling, name);
}

std::shared_ptr<const ObjectModel> ObjectModel::LoadMesh(const std::string& path, LengthUnit unit,
                                                         const SamplingOptions& sampling,
                                                         const std::string& name) {
  CheckSamplingOptions(sampling, path);
  return FromMeshSoup(ReadMeshSoup(path, unit), path, sampling, name);
}

std::shared_ptr<const ObjectModel> ObjectModel::LoadMeshFromMemory(
    const std::string& bytes, const std::string& format_hint, LengthUnit unit,
    const SamplingOptions& sampling, const std::string& name) {
  const std::string source = MemoryMeshSource(format_hint);
  CheckSamplingOptions(sampling, source);
  return FromMeshSoup(ReadMeshSoupFromMemory(bytes, format_hint, unit), source, sampling, name);
}

// ---------------------------------------------------------------------------------
// Primitives. Each samples exactly: pick a part with probability proportional to
// its area, then a point uniform by area on that part.

std::shared_ptr<const ObjectModel> ObjectModel::MakeSphere(double radius,
                                                           const SamplingOptions& sampling,
                                                           const std::string& name) {
  CheckDimension(radius, "sphere", "radius");
  const std::string source = "sphere:radius=" + FormatNumber(radius);
  CheckSamplingOptions(sampling, source);
  auto model = internal::ObjectModelBuilder::New();
  model->shape_ = Shape::kSphere;
  model->sphere_radius_ = radius;
  ObjectReport& r = model->report_;
  r.source = source;
  r.name = name.empty() ? source : name;
  r.kind = "sphere";
  r.area = 4.0 * std::numbers::pi * radius * radius;
  r.volume = 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  r.centroid_kind = "volume";
  r.bbox_min_O = Eigen::Vector3d::Constant(-radius);
  r.bbox_max_O = Eigen::Vector3d::Constant(radius);
  r.characteristic_length = radius;
  CheckObjectSize(r.characteristic_length, source);
  Rng rng(sampling.seed);
  model->samples_.resize(static_cast<std::size_t>(sampling.count));
  for (SurfaceSample& s : model->samples_) {
    // Archimedes: z is uniform on [-1, 1] for a uniform point on the sphere.
    const double z = 1.0 - 2.0 * rng.Uniform();
    const double phi = 2.0 * std::numbers::pi * rng.Uniform();
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Eigen::Vector3d u(rho * std::cos(phi), rho * std::sin(phi), z);
    s.p_OS = radius * u;
    s.n_O = -u;
    s.triangle = -1;
  }
  return model;
}

std::shared_ptr<const ObjectModel> ObjectModel::MakeCylinder(double radius, double height,
                                                             const SamplingOptions& sampling,
                                                             const std::string& name) {
  CheckDimension(radius, "cylinder", "radius");
  CheckDimension(height, "cylinder", "height");
  const std::string source =
      "cylinder:radius=" + FormatNumber(radius) + ",height=" + FormatNumber(height);
  CheckSamplingOptions(sampling, source);
  auto model = internal::ObjectModelBuilder::New();
  model->shape_ = Shape::kCylinder;
  model->cylinder_radius_ = radius;
  model->cylinder_height_ = height;
  ObjectReport& r = model->report_;
  r.source = source;
  r.name = name.empty() ? source : name;
  r.kind = "cylinder";
  const double cap_area = std::numbers::pi * radius * radius;
  const double side_area = 2.0 * std::numbers::pi * radius * height;
  r.area = side_area + 2.0 * cap_area;
  r.volume = cap_area * height;
  r.centroid_kind = "volume";
  r.bbox_min_O = Eigen::Vector3d(-radius, -radius, -0.5 * height);
  r.bbox_max_O = Eigen::Vector3d(radius, radius, 0.5 * height);
  r.characteristic_length = std::hypot(radius, 0.5 * height);
  CheckObjectSize(r.characteristic_length, source);
  Rng rng(sampling.seed);
  model->samples_.resize(static_cast<std::size_t>(sampling.count));
  for (SurfaceSample& s : model->samples_) {
    const double part = rng.Uniform() * r.area;
    const double phi = 2.0 * std::numbers::pi * rng.Uniform();
    const double c = std::cos(phi);
    const double sn = std::sin(phi);
    if (part < side_area) {
      const double z = height * (rng.Uniform() - 0.5);
      s.p_OS = Eigen::Vector3d(radius * c, radius * sn, z);
      s.n_O = Eigen::Vector3d(-c, -sn, 0.0);
    } else {
      const bool top = part < side_area + cap_area;
      const double rho = radius * std::sqrt(rng.Uniform());
      const double z = top ? 0.5 * height : -0.5 * height;
      s.p_OS = Eigen::Vector3d(rho * c, rho * sn, z);
      s.n_O = Eigen::Vector3d(0.0, 0.0, top ? -1.0 : 1.0);
    }
    s.triangle = -1;
  }
  return model;
}

std::shared_ptr<const ObjectModel> ObjectModel::MakeBox(const Eigen::Vector3d& size,
                                                        const SamplingOptions& sampling,
                                                        const std::string& name) {
  CheckDimension(size.x(), "box", "x");
  CheckDimension(size.y(), "box", "y");
  CheckDimension(size.z(), "box", "z");
  const std::string source = "box:x=" + FormatNumber(size.x()) + ",y=" + FormatNumber(size.y()) +
                             ",z=" + FormatNumber(size.z());
  CheckSamplingOptions(sampling, source);
  auto model = internal::ObjectModelBuilder::New();
  model->shape_ = Shape::kBox;
  model->box_size_ = size;
  ObjectReport& r = model->report_;
  r.source = source;
  r.name = name.empty() ? source : name;
  r.kind = "box";
  // Face pair normal to axis k has area size[i] * size[j] (i, j the other two).
  const Eigen::Vector3d face_area(size.y() * size.z(), size.x() * size.z(), size.x() * size.y());
  r.area = 2.0 * face_area.sum();
  r.volume = size.prod();
  r.centroid_kind = "volume";
  const Eigen::Vector3d half = 0.5 * size;
  r.bbox_min_O = -half;
  r.bbox_max_O = half;
  r.characteristic_length = half.norm();
  CheckObjectSize(r.characteristic_length, source);
  Rng rng(sampling.seed);
  model->samples_.resize(static_cast<std::size_t>(sampling.count));
  for (SurfaceSample& s : model->samples_) {
    double part = rng.Uniform() * r.area;
    int axis = 0;
    while (axis < 2 && part >= 2.0 * face_area[axis]) {
      part -= 2.0 * face_area[axis];
      ++axis;
    }
    const bool positive = part < face_area[axis];
    const int i = (axis + 1) % 3;
    const int j = (axis + 2) % 3;
    Eigen::Vector3d p;
    p[axis] = positive ? half[axis] : -half[axis];
    p[i] = size[i] * (rng.Uniform() - 0.5);
    p[j] = size[j] * (rng.Uniform() - 0.5);
    s.p_OS = p;
    s.n_O = Eigen::Vector3d::Zero();
    s.n_O[axis] = positive ? -1.0 : 1.0;
    s.triangle = -1;
  }
  return model;
}

// ---------------------------------------------------------------------------------
double ObjectModel::CalcDistanceToSurface(const Eigen::Vector3d& p_O) const {
  switch (shape_) {
    case Shape::kSphere:
      return std::abs(p_O.norm() - sphere_radius_);
    case Shape::kCylinder: {
      // By symmetry the nearest point lies in p's half-plane through the axis, where
      // the surface is the rectangle boundary minus the axis: the lateral segment
      // rho = R, |z| <= H/2, and the caps z = +-H/2, rho <= R.
      const double rho = std::hypot(p_O.x(), p_O.y());
      const double half_h = 0.5 * cylinder_height_;
      const double dz_side = std::max(std::abs(p_O.z()) - half_h, 0.0);
      const double d_side = std::hypot(rho - cylinder_radius_, dz_side);
      const double drho_cap = std::max(rho - cylinder_radius_, 0.0);
      const double d_cap = std::hypot(drho_cap, std::abs(p_O.z()) - half_h);
      return std::min(d_side, d_cap);
    }
    case Shape::kBox: {
      const Eigen::Vector3d half = 0.5 * box_size_;
      const Eigen::Vector3d q = p_O.cwiseAbs() - half;
      const double outside = q.cwiseMax(0.0).norm();
      if (outside > 0.0) return outside;
      return -q.maxCoeff();  // inside: nearest face
    }
    case Shape::kMesh:
      break;
  }
  double best = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3i& t : triangles_) {
    const Eigen::Vector3d q =
        internal::ClosestPointOnTriangle(p_O, vertices_[t[0]], vertices_[t[1]], vertices_[t[2]]);
    best = std::min(best, (q - p_O).squaredNorm());
  }
  return std::sqrt(best);
}

MeshSpec ParseMeshSpec(const std::string& spec) {
  if (IsPrimitiveSpec(spec)) {
    throw std::invalid_argument("object spec '" + spec + "' is a primitive, not a mesh file");
  }
  MeshSpec mesh{spec, LengthUnit::kMetre};
  constexpr const char* kScale = ":scale=";
  const std::size_t at = spec.rfind(kScale);
  // "torus:r=1" is a mistyped primitive, not a file (unless there is one so named).
  if (LooksLikePrimitiveSpec(spec)) {
    const std::size_t colon = spec.find(':');
    std::error_code error;
    const std::string without_scale = at == std::string::npos ? spec : spec.substr(0, at);
    if (!std::filesystem::exists(without_scale, error)) {
      throw std::invalid_argument("object spec '" + spec + "': unknown primitive '" + spec.substr(0, colon) +
                                  "' (sphere, cylinder, box)");
    }
  }
  if (at != std::string::npos) {
    const std::string unit_text = spec.substr(at + std::strlen(kScale));
    mesh.path = spec.substr(0, at);
    try {
      mesh.unit = ParseLengthUnit(unit_text);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("object spec '" + spec + "': bad scale=" + unit_text + ": " +
                                  e.what());
    }
  }
  if (mesh.path.empty()) {
    throw std::invalid_argument("object spec '" + spec + "': empty mesh path");
  }
  return mesh;
}

// ---------------------------------------------------------------------------------
std::shared_ptr<const ObjectModel> ObjectModel::FromSpec(const std::string& spec,
                                                         const SamplingOptions& sampling,
                                                         const std::string& name) {
  const auto starts_with = [&spec](const char* prefix) {
    return spec.rfind(prefix, 0) == 0;
  };
  if (starts_with("sphere:")) {
    const auto v = ParsePrimitiveParams(spec, "sphere", spec.substr(7), {"radius"});
    return MakeSphere(v.at("radius"), sampling, name);
  }
  if (starts_with("cylinder:")) {
    const auto v = ParsePrimitiveParams(spec, "cylinder", spec.substr(9), {"radius", "height"});
    return MakeCylinder(v.at("radius"), v.at("height"), sampling, name);
  }
  if (starts_with("box:")) {
    const auto v = ParsePrimitiveParams(spec, "box", spec.substr(4), {"x", "y", "z"});
    return MakeBox(Eigen::Vector3d(v.at("x"), v.at("y"), v.at("z")), sampling, name);
  }
  const MeshSpec mesh = ParseMeshSpec(spec);
  return LoadMesh(mesh.path, mesh.unit, sampling, name);
}

}  // namespace grasp
