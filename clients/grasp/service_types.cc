#include "grasp/service_types.h"

namespace grasp {

std::string_view ToString(ReplyStatus status) {
  switch (status) {
    case ReplyStatus::kOk: return "OK";
    case ReplyStatus::kBusy: return "BUSY";
    case ReplyStatus::kUnknownObject: return "UNKNOWN_OBJECT";
    case ReplyStatus::kBadRequest: return "BAD_REQUEST";
    case ReplyStatus::kDeadlineExceeded: return "DEADLINE_EXCEEDED";
    case ReplyStatus::kShuttingDown: return "SHUTTING_DOWN";
    case ReplyStatus::kInternalError: return "INTERNAL_ERROR";
  }
  return "INTERNAL_ERROR";
}

Id16 ObjectIdOf(const Id16& service_id, std::string_view name) {
  // FNV-1a, 128 bits (offset basis and prime from the FNV specification).
  __extension__ using U128 = unsigned __int128;
  const U128 kOffsetBasis = (static_cast<U128>(0x6c62272e07bb0142ULL) << 64) | 0x62b821756295c58dULL;
  const U128 kPrime = (static_cast<U128>(0x0000000001000000ULL) << 64) | 0x000000000000013bULL;
  U128 hash = kOffsetBasis;
  for (const std::uint8_t octet : service_id) {
    hash ^= octet;
    hash *= kPrime;
  }
  for (const char c : name) {
    hash ^= static_cast<std::uint8_t>(c);
    hash *= kPrime;
  }
  Id16 id{};
  for (int i = 15; i >= 0; --i) {
    id[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(hash & 0xff);
    hash >>= 8;
  }
  return id;
}

}  // namespace grasp
