#pragma once
// The byte protocol between graspd and its mesh parser child (graspd-mesh-parser):
// one request on the child's stdin, one reply on its stdout, native byte order
// (both ends are the same build on the same machine). Internal to the service.
//
// Request: "GMSREQ1\0", u8 kind (1 bytes, 2 file), u8 unit (0 m, 1 cm, 2 mm),
//          u16 0, u32 hint length, u64 payload length, hint, payload (the mesh
//          bytes, or the path of a file already checked by the parent).
// Reply:   "GMSREP1\0", u8 status, then
//          kOk:    u64 vertices, u64 triangles, u32 warnings, 3 f64 per vertex,
//                  3 i32 per triangle, per warning u32 length + text;
//          others: u32 length + message.
// The parent treats the reply as untrusted: DecodeReply checks every length
// against the bytes actually received, and FromMeshSoup checks the geometry.

#include <cstdint>
#include <string>
#include <string_view>

#include "grasp/object_model.h"

namespace grasp::service::internal {

enum class ParseKind : std::uint8_t { kBytes = 1, kFile = 2 };

enum class ReplyStatus : std::uint8_t {
  kOk = 0,
  kRuntimeError = 1,     ///< std::runtime_error from the parse (assimp's message)
  kInvalidArgument = 2,  ///< std::invalid_argument from the parse (NaN coordinates, ...)
  kOutOfMemory = 3,      ///< std::bad_alloc: the address-space limit was reached
};

struct ParseRequest {
  ParseKind kind{ParseKind::kBytes};
  LengthUnit unit{LengthUnit::kMetre};
  std::string format_hint;  ///< kBytes only
  std::string payload;      ///< the mesh bytes, or the file path
};

/// Longest error message or warning a reply may carry.
inline constexpr std::uint32_t kMaxReplyText = 64 * 1024;
/// Longest format hint a request may carry.
inline constexpr std::uint32_t kMaxHintBytes = 64;
/// Size of the fixed request header (magic, kind, unit, lengths).
inline constexpr std::size_t kRequestHeaderBytes = 24;

/// The request header (without hint and payload, which follow it as they are, so
/// that the parent need not copy the mesh bytes).
std::string EncodeRequestHeader(ParseKind kind, LengthUnit unit, std::string_view format_hint,
                                std::uint64_t payload_bytes);

struct RequestHeader {
  ParseKind kind;
  LengthUnit unit;
  std::uint32_t hint_bytes;
  std::uint64_t payload_bytes;
};
/// Reads the header's hint and payload lengths. @throws std::runtime_error for a
/// bad magic, kind, unit, or a hint over kMaxHintBytes or payload over
/// `max_payload_bytes`.
RequestHeader DecodeRequestHeader(std::string_view header, std::uint64_t max_payload_bytes);

std::string EncodeSoupReply(const MeshSoup& soup);
std::string EncodeErrorReply(ReplyStatus status, std::string_view message);

struct DecodedReply {
  ReplyStatus status{ReplyStatus::kOk};
  MeshSoup soup;        ///< kOk
  std::string message;  ///< otherwise
};
/// @throws std::runtime_error saying what is malformed (bad magic or status,
///         lengths that disagree with the bytes, too many warnings, text too long).
DecodedReply DecodeReply(std::string_view bytes);

}  // namespace grasp::service::internal
