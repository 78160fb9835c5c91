#include "grasp/dds_entities.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <system_error>

namespace grasp::dds {
namespace {

namespace fs = std::filesystem;

constexpr const char* kConfigFile = "cyclonedds-loopback.xml";

Guid ToGuid(const dds_guid_t& g) {
  Guid out{};
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = g.v[i];
  return out;
}

std::string FindAndSetConfig() {
  if (const char* uri = std::getenv("CYCLONEDDS_URI"); uri != nullptr) return uri;
  std::vector<fs::path> candidates;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path dir = exe.parent_path();
    candidates.push_back(dir / ".." / ".." / "deploy" / kConfigFile);  // <build>/bin or <build>/tests
    candidates.push_back(dir / ".." / "share" / "graspd" / kConfigFile);  // <prefix>/bin
  }
#ifdef GRASPD_INSTALL_DDS_CONFIG
  candidates.emplace_back(GRASPD_INSTALL_DDS_CONFIG);
#endif
#ifdef GRASPD_SOURCE_DDS_CONFIG
  candidates.emplace_back(GRASPD_SOURCE_DDS_CONFIG);  // a build folder outside the source tree
#endif
  std::string searched;
  for (const fs::path& candidate : candidates) {
    const fs::path canonical = fs::weakly_canonical(candidate, ec);
    if (!ec && fs::is_regular_file(canonical, ec)) {
      std::string uri = "file://";  // appended, not operator+: GCC 12 warns falsely (-Wrestrict)
      uri += canonical.string();
      if (setenv("CYCLONEDDS_URI", uri.c_str(), 1) != 0) {
        throw std::runtime_error("cannot set CYCLONEDDS_URI to " + uri);
      }
      return uri;
    }
    searched.append(" ").append(candidate.lexically_normal().string());
  }
  throw std::runtime_error(
      "CYCLONEDDS_URI is unset and graspd's loopback DDS configuration was not found "
      "(searched:" + searched + "); set CYCLONEDDS_URI=file:///path/to/cyclonedds.xml "
      "rather than use Cyclone's multicast default");
}

}  // namespace

std::string ToHex(const Guid& guid) {
  std::string out;
  char buf[3];
  for (std::uint8_t b : guid) {
    std::snprintf(buf, sizeof buf, "%02x", b);
    out += buf;
  }
  return out;
}

DdsError::DdsError(const std::string& what, dds_return_t code)
    : std::runtime_error(what + ": " + dds_strretcode(code)), code_(code) {}

dds_return_t Check(dds_return_t rc, const char* what) {
  if (rc < 0) throw DdsError(what, rc);
  return rc;
}

std::string EnsureDdsConfig() {
  // Once per process: the first caller decides; later callers see the result.
  static std::mutex mutex;
  static std::string uri;
  std::lock_guard<std::mutex> lock(mutex);
  if (uri.empty()) uri = FindAndSetConfig();
  return uri;
}

Participant::Participant(dds_domainid_t domain_id) : domain_id_(domain_id) {
  EnsureDdsConfig();
  Entity created(Check(dds_create_participant(domain_id, nullptr, nullptr), "dds_create_participant"));
  dds_guid_t guid;
  Check(dds_get_guid(created.handle(), &guid), "dds_get_guid");
  guid_ = ToGuid(guid);
  static_cast<Entity&>(*this) = std::move(created);
}

Topic::Topic(const Participant& participant, const dds_topic_descriptor_t* descriptor,
             const char* name, const Qos& qos)
    : Entity(Check(dds_create_topic(participant.handle(), descriptor, name, qos.get(), nullptr),
                   "dds_create_topic")) {}

std::vector<Guid> MatchedReaderParticipants(dds_entity_t writer) {
  // Matching can change between calls: grow the buffer until it holds them all.
  std::vector<dds_instance_handle_t> handles(16);
  std::size_t count = 0;
  for (;;) {
    const dds_return_t n = Check(dds_get_matched_subscriptions(writer, handles.data(), handles.size()),
                                 "dds_get_matched_subscriptions");
    count = static_cast<std::size_t>(n);
    if (count <= handles.size()) break;
    handles.resize(count);
  }
  std::vector<Guid> out;
  out.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    dds_builtintopic_endpoint_t* data = dds_get_matched_subscription_data(writer, handles[i]);
    if (data == nullptr) continue;  // unmatched meanwhile
    out.push_back(ToGuid(data->participant_key));
    dds_builtintopic_free_endpoint(data);
  }
  return out;
}

bool MatchedParticipants::Contains(const Guid& participant) {
  std::lock_guard<std::mutex> lock(mutex_);
  dds_publication_matched_status_t status{};
  Check(dds_get_publication_matched_status(writer_, &status), "dds_get_publication_matched_status");
  if (!valid_ || status.total_count != total_ || status.current_count != current_) {
    participants_ = MatchedReaderParticipants(writer_);
    total_ = status.total_count;
    current_ = status.current_count;
    valid_ = true;
  }
  return std::find(participants_.begin(), participants_.end(), participant) != participants_.end();
}

std::optional<Guid> WriterParticipants::Find(dds_instance_handle_t publication) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = participants_.find(publication);
  if (it != participants_.end()) return it->second;
  dds_builtintopic_endpoint_t* data = dds_get_matched_publication_data(reader_, publication);
  if (data == nullptr) return std::nullopt;
  const Guid guid = ToGuid(data->participant_key);
  dds_builtintopic_free_endpoint(data);
  // Every client run is a new writer: forget them all now and then rather than
  // track each one's leaving.
  if (participants_.size() >= kMaxRemembered) participants_.clear();
  participants_.emplace(publication, guid);
  return guid;
}

GuardCondition::GuardCondition(const Participant& participant)
    : Entity(Check(dds_create_guardcondition(participant.handle()), "dds_create_guardcondition")) {}

void GuardCondition::Set(bool triggered) const {
  Check(dds_set_guardcondition(handle(), triggered), "dds_set_guardcondition");
}

bool GuardCondition::triggered() const {
  bool value = false;
  Check(dds_read_guardcondition(handle(), &value), "dds_read_guardcondition");
  return value;
}

ReadCondition::ReadCondition(const Entity& reader)
    : Entity(Check(dds_create_readcondition(reader.handle(), DDS_ANY_STATE), "dds_create_readcondition")) {}

WaitSet::WaitSet(const Participant& participant)
    : Entity(Check(dds_create_waitset(participant.handle()), "dds_create_waitset")) {}

void WaitSet::Attach(const Entity& entity, dds_attach_t token) const {
  Check(dds_waitset_attach(handle(), entity.handle(), token), "dds_waitset_attach");
}

void WaitSet::Detach(const Entity& entity) const {
  Check(dds_waitset_detach(handle(), entity.handle()), "dds_waitset_detach");
}

std::vector<dds_attach_t> WaitSet::Wait(std::chrono::nanoseconds timeout) const {
  std::array<dds_attach_t, 16> triggered{};
  const dds_duration_t reltimeout = timeout.count() < 0 ? DDS_INFINITY : timeout.count();
  const dds_return_t n = Check(dds_waitset_wait(handle(), triggered.data(), triggered.size(), reltimeout),
                               "dds_waitset_wait");
  const std::size_t count = std::min(static_cast<std::size_t>(n), triggered.size());
  return {triggered.begin(), triggered.begin() + static_cast<std::ptrdiff_t>(count)};
}

}  // namespace grasp::dds
