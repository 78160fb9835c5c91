#include "mesh_parser_protocol.h"

#include <cstring>
#include <stdexcept>

namespace grasp::service::internal {
namespace {

constexpr char kRequestMagic[8] = {'G', 'M', 'S', 'R', 'E', 'Q', '1', '\0'};
constexpr char kReplyMagic[8] = {'G', 'M', 'S', 'R', 'E', 'P', '1', '\0'};

template <typename T>
void Put(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out->append(bytes, sizeof(T));
}

// Reads from a byte view with bounds checks; every failure names the field.
class Reader {
 public:
  explicit Reader(std::string_view bytes) : bytes_(bytes) {}
  template <typename T>
  T Get(const char* field) {
    Need(sizeof(T), field);
    T value;
    std::memcpy(&value, bytes_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return value;
  }
  std::string_view Take(std::uint64_t count, const char* field) {
    Need(count, field);
    const std::string_view out = bytes_.substr(at_, static_cast<std::size_t>(count));
    at_ += static_cast<std::size_t>(count);
    return out;
  }
  std::uint64_t remaining() const { return bytes_.size() - at_; }

 private:
  void Need(std::uint64_t count, const char* field) const {
    if (count > remaining()) {
      throw std::runtime_error(std::string(field) + " needs " + std::to_string(count) +
                               " bytes, " + std::to_string(remaining()) + " left");
    }
  }
  std::string_view bytes_;
  std::size_t at_{0};
};

std::uint8_t UnitCode(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::kMetre:
      return 0;
    case LengthUnit::kCentimetre:
      return 1;
    case LengthUnit::kMillimetre:
      return 2;
  }
  throw std::invalid_argument("length unit " + std::to_string(static_cast<int>(unit)) +
                              " is not a LengthUnit");
}

}  // namespace

std::string EncodeRequestHeader(ParseKind kind, LengthUnit unit, std::string_view format_hint,
                                std::uint64_t payload_bytes) {
  std::string out(kRequestMagic, sizeof kRequestMagic);
  Put<std::uint8_t>(&out, static_cast<std::uint8_t>(kind));
  Put<std::uint8_t>(&out, UnitCode(unit));
  Put<std::uint16_t>(&out, 0);
  Put<std::uint32_t>(&out, static_cast<std::uint32_t>(format_hint.size()));
  Put<std::uint64_t>(&out, payload_bytes);
  return out;
}

RequestHeader DecodeRequestHeader(std::string_view header, std::uint64_t max_payload_bytes) {
  Reader in(header);
  if (in.Take(sizeof kRequestMagic, "request magic") !=
      std::string_view(kRequestMagic, sizeof kRequestMagic)) {
    throw std::runtime_error("request: bad magic");
  }
  RequestHeader out{};
  const std::uint8_t kind = in.Get<std::uint8_t>("request kind");
  if (kind != static_cast<std::uint8_t>(ParseKind::kBytes) &&
      kind != static_cast<std::uint8_t>(ParseKind::kFile)) {
    throw std::runtime_error("request: kind " + std::to_string(kind) + " is not 1 or 2");
  }
  out.kind = static_cast<ParseKind>(kind);
  const std::uint8_t unit = in.Get<std::uint8_t>("request unit");
  if (unit > 2) throw std::runtime_error("request: unit " + std::to_string(unit) + " is not 0..2");
  out.unit = unit == 0 ? LengthUnit::kMetre
                       : (unit == 1 ? LengthUnit::kCentimetre : LengthUnit::kMillimetre);
  in.Get<std::uint16_t>("request padding");
  out.hint_bytes = in.Get<std::uint32_t>("request hint length");
  out.payload_bytes = in.Get<std::uint64_t>("request payload length");
  if (out.hint_bytes > kMaxHintBytes) {
    throw std::runtime_error("request: format hint of " + std::to_string(out.hint_bytes) +
                             " bytes, at most " + std::to_string(kMaxHintBytes));
  }
  if (out.payload_bytes > max_payload_bytes) {
    throw std::runtime_error("request: payload of " + std::to_string(out.payload_bytes) +
                             " bytes, at most " + std::to_string(max_payload_bytes));
  }
  return out;
}

std::string EncodeSoupReply(const MeshSoup& soup) {
  std::string out(kReplyMagic, sizeof kReplyMagic);
  out.reserve(out.size() + 21 + soup.vertices.size() * 24 + soup.triangles.size() * 12);
  Put<std::uint8_t>(&out, static_cast<std::uint8_t>(ReplyStatus::kOk));
  Put<std::uint64_t>(&out, soup.vertices.size());
  Put<std::uint64_t>(&out, soup.triangles.size());
  Put<std::uint32_t>(&out, static_cast<std::uint32_t>(soup.warnings.size()));
  for (const Eigen::Vector3d& v : soup.vertices) {
    for (int d = 0; d < 3; ++d) Put<double>(&out, v[d]);
  }
  for (const Eigen::Vector3i& t : soup.triangles) {
    for (int j = 0; j < 3; ++j) Put<std::int32_t>(&out, t[j]);
  }
  for (const std::string& w : soup.warnings) {
    const std::string_view text = std::string_view(w).substr(0, kMaxReplyText);
    Put<std::uint32_t>(&out, static_cast<std::uint32_t>(text.size()));
    out.append(text);
  }
  return out;
}

std::string EncodeErrorReply(ReplyStatus status, std::string_view message) {
  std::string out(kReplyMagic, sizeof kReplyMagic);
  Put<std::uint8_t>(&out, static_cast<std::uint8_t>(status));
  const std::string_view text = message.substr(0, kMaxReplyText);
  Put<std::uint32_t>(&out, static_cast<std::uint32_t>(text.size()));
  out.append(text);
  return out;
}

DecodedReply DecodeReply(std::string_view bytes) {
  Reader in(bytes);
  if (in.Take(sizeof kReplyMagic, "reply magic") !=
      std::string_view(kReplyMagic, sizeof kReplyMagic)) {
    throw std::runtime_error("reply: bad magic");
  }
  DecodedReply out;
  const std::uint8_t status = in.Get<std::uint8_t>("reply status");
  if (status > static_cast<std::uint8_t>(ReplyStatus::kOutOfMemory)) {
    throw std::runtime_error("reply: status " + std::to_string(status) + " is not 0..3");
  }
  out.status = static_cast<ReplyStatus>(status);
  if (out.status != ReplyStatus::kOk) {
    const std::uint32_t length = in.Get<std::uint32_t>("reply message length");
    if (length > kMaxReplyText) {
      throw std::runtime_error("reply: message of " + std::to_string(length) + " bytes");
    }
    out.message = std::string(in.Take(length, "reply message"));
  } else {
    const std::uint64_t vertices = in.Get<std::uint64_t>("reply vertex count");
    const std::uint64_t triangles = in.Get<std::uint64_t>("reply triangle count");
    const std::uint32_t warnings = in.Get<std::uint32_t>("reply warning count");
    // Counts are checked against the bytes before anything is allocated for them.
    if (vertices > in.remaining() / 24 || triangles > in.remaining() / 12 ||
        vertices * 24 + triangles * 12 > in.remaining()) {
      throw std::runtime_error("reply: " + std::to_string(vertices) + " vertices and " +
                               std::to_string(triangles) + " triangles do not fit its " +
                               std::to_string(bytes.size()) + " bytes");
    }
    if (warnings > kMaxMeshSoupWarnings) {
      throw std::runtime_error("reply: " + std::to_string(warnings) + " warnings, at most " +
                               std::to_string(kMaxMeshSoupWarnings));
    }
    const std::string_view vertex_bytes = in.Take(vertices * 24, "reply vertices");
    const std::string_view triangle_bytes = in.Take(triangles * 12, "reply triangles");
    out.soup.vertices.resize(static_cast<std::size_t>(vertices));
    for (std::size_t i = 0; i < out.soup.vertices.size(); ++i) {
      std::memcpy(out.soup.vertices[i].data(), vertex_bytes.data() + 24 * i, 24);
    }
    out.soup.triangles.resize(static_cast<std::size_t>(triangles));
    for (std::size_t i = 0; i < out.soup.triangles.size(); ++i) {
      std::memcpy(out.soup.triangles[i].data(), triangle_bytes.data() + 12 * i, 12);
    }
    for (std::uint32_t w = 0; w < warnings; ++w) {
      const std::uint32_t length = in.Get<std::uint32_t>("reply warning length");
      if (length > kMaxReplyText) {
        throw std::runtime_error("reply: warning of " + std::to_string(length) + " bytes");
      }
      out.soup.warnings.emplace_back(in.Take(length, "reply warning"));
    }
  }
  if (in.remaining() != 0) {
    throw std::runtime_error("reply: " + std::to_string(in.remaining()) + " bytes after its end");
  }
  return out;
}

}  // namespace grasp::service::internal
