// graspctl's online verbs: plan (without --local), objects, load, unload and
// status, all over DDS through grasp::Client (clients/grasp/client.h).
//
// Exit codes (commands.h): 0 done; 1 the request may succeed later (BUSY, a
// deadline, a shutdown, an internal error, no reply in time, graspd lost); 2 bad
// usage, bad local input (an unreadable workspace or mesh file) or a request
// graspd refused as such (BAD_REQUEST, UNKNOWN_OBJECT).
// With --json, the result (or {"status", "message"} once a request was sent and
// failed) is one JSON object on stdout; human-readable text otherwise. Errors
// always go to stderr too; usage errors only there.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "args.h"
#include "commands.h"
#include "input_files.h"
#include "plan_options.h"
#include "plan_table.h"

#if __has_include("grasp/client.h")
#include <nlohmann/json.hpp>

#include "grasp/client.h"
#include "grasp/dds_entities.h"
#include "grasp/internal/error_format.h"
#include "grasp/text_escape.h"
#include "grasp/workspace_json.h"
#define GRASPCTL_HAS_DDS 1
#else
#define GRASPCTL_HAS_DDS 0
#endif

namespace graspctl {

#if GRASPCTL_HAS_DDS
namespace {

using nlohmann::json;
using std::chrono::milliseconds;

constexpr std::int64_t kDefaultPlanTimeoutMs = 60000;  // above graspd's longest deadline (60 s by default)
constexpr std::int64_t kDefaultTimeoutMs = 10000;
// A mesh load may take up to graspd's mesh sandbox wall limit (30 s) before
// graspd answers with the parser's error; wait past it to show that error.
constexpr std::int64_t kDefaultLoadTimeoutMs = 45000;
constexpr std::int64_t kDefaultSets = 10000;  // as plan --local

static_assert(grasp::kMaxDomainId == 232, "the --domain help below names the limit");
constexpr const char* kCommonHelp =
    "  --domain ID       DDS domain of graspd (0..232, default 0)\n"
    "  --json            one JSON object on stdout\n";
constexpr const char* kRestartHelp =
    "  --wait-through-restart   when graspd is lost, keep re-sending the same request to a\n"
    "                    graspd that comes back, until the timeout\n";

constexpr const char* kPlanHelp =
    "usage: graspctl plan --object NAME --mu X [--candidates N] [--time-ms T] [--top K]\n"
    "                     [--seed S] [--method geometric|exact] [--workspace FILE.json | --fingers N]\n"
    "                     [--cone-edges N] [--deadline-ms T] [--threads N] [--domain ID]\n"
    "                     [--timeout-ms T] [--wait-through-restart] [--classify-all] [--json]\n"
    "  plans on graspd's catalogue object NAME (see 'graspctl objects'); without --local\n"
    "  --candidates N    contact sets drawn (default 10000)\n"
    "  --time-ms T       wall-time budget of the search and ranking together, ms, > 0\n"
    "                    (default none); alone, the sets are bounded by graspd's limit only\n"
    "  --deadline-ms T   longest time graspd may take from receipt to reply (default: graspd's)\n"
    "  --threads N       accepted for compatibility with --local; graspd sizes its own pool\n"
    "  --classify-all    exact test on every set, for complete statistics (as with --local)\n"
    "  --timeout-ms T    give up when graspd has not answered within T ms (default 60000)\n";

constexpr const char* kObjectsHelp =
    "usage: graspctl objects [--domain ID] [--timeout-ms T] [--json]\n"
    "  --timeout-ms T    give up when no graspd has answered within T ms (default 10000)\n";
constexpr const char* kLoadHelp =
    "usage: graspctl load --name NAME (--file PATH | --mesh LOCAL_FILE | --primitive SPEC)\n"
    "                     [--unit m|cm|mm] [--format EXT] [--samples N] [--sample-seed S]\n"
    "                     [--domain ID] [--timeout-ms T] [--wait-through-restart] [--json]\n"
    "  --file PATH       a mesh file on graspd's machine, under its model root\n"
    "  --mesh FILE       a local mesh file, uploaded (format from --format or its extension)\n"
    "  --primitive SPEC  sphere:radius=R | cylinder:radius=R,height=H | box:x=X,y=Y,z=Z\n"
    "  --unit U          length unit of the mesh file: m (default), cm, mm (not with --primitive)\n"
    "  --format EXT      format of the --mesh upload (default: its extension); --mesh only\n"
    "  --samples N       surface samples (default 0: graspd's, 20000 unless configured)\n"
    "  --sample-seed S   seed of the samples, >= 0 (default 1; 0 means 1 too)\n"
    "  --timeout-ms T    give up when graspd has not answered within T ms (default 45000:\n"
    "                    longer than graspd's 30 s limit on parsing a mesh, so that its\n"
    "                    error is shown rather than a timeout)\n"
    "  a NAME already loaded is refused: unload it first\n";
constexpr const char* kUnloadHelp =
    "usage: graspctl unload --name NAME [--domain ID] [--timeout-ms T] [--wait-through-restart] [--json]\n"
    "  --timeout-ms T    give up when graspd has not answered within T ms (default 10000)\n";
constexpr const char* kStatusHelp =
    "usage: graspctl status [--domain ID] [--timeout-ms T] [--json]\n"
    "  --timeout-ms T    give up when no graspd has answered within T ms (default 10000)\n";

/// Prints `help` and returns true when --help or -h is among the arguments;
/// `restart`: the verb takes --wait-through-restart.
bool WantsHelp(Args args, const char* help, bool restart) {
  for (const std::string& a : args) {
    if (a == "--help" || a == "-h") {
      std::cout << help << kCommonHelp << (restart ? kRestartHelp : "");
      return true;
    }
  }
  return false;
}

int DomainOf(const ArgParser& parser) {
  const std::int64_t domain = parser.Int("domain").value_or(0);
  if (domain < 0 || domain > grasp::kMaxDomainId) {
    throw UsageError{"option --domain must be in 0.." + std::to_string(grasp::kMaxDomainId) + ", got " +
                     std::to_string(domain)};
  }
  return static_cast<int>(domain);
}

milliseconds TimeoutOf(const ArgParser& parser, std::int64_t default_ms) {
  const std::int64_t ms = parser.Int("timeout-ms").value_or(default_ms);
  // A week at most: beyond, the deadline's clock arithmetic would overflow (and
  // 9223372036854775807 ms gave up at once).
  constexpr std::int64_t kMaxTimeoutMs = std::int64_t{7} * 24 * 3600 * 1000;
  if (ms <= 0 || ms > kMaxTimeoutMs) {
    throw UsageError{"option --timeout-ms must be in 1.." + std::to_string(kMaxTimeoutMs) + ", got " + std::to_string(ms)};
  }
  return milliseconds(ms);
}

grasp::ClientOptions ClientOptionsOf(const ArgParser& parser) {
  grasp::ClientOptions options;
  options.domain_id = DomainOf(parser);
  // By default a call fails as soon as its service is lost; with the flag it
  // keeps re-sending (same request id) to a service that comes back, until the timeout.
  options.fail_when_service_lost = !parser.Has("wait-through-restart");
  return options;
}

// A failure: the message on stderr and, with --json, {"status", "message"} on
// stdout, so that scripts reading stdout see every outcome.
// The terminal sees the message escaped: it may repeat what a service (any
// participant on the domain) sent. JSON escapes it by itself.
int Fail(const char* verb, const std::string& status, const std::string& message, bool as_json, int exit_code) {
  std::cerr << "graspctl " << verb << ": " << grasp::EscapeControls(message) << "\n";
  if (as_json) std::cout << grasp::internal::DumpJson(json{{"status", status}, {"message", message}}, 2) << "\n";
  return exit_code;
}

// `note` is appended to the message.
int TimedOut(const char* verb, milliseconds timeout, int domain, bool as_json, const std::string& note = "") {
  return Fail(verb, "TIMEOUT",
              "no reply from graspd within " + std::to_string(timeout.count()) + " ms (DDS domain " +
                  std::to_string(domain) + ")" + note,
              as_json, 1);
}

/// No graspd was discovered at all (status, objects): as a timeout, exit 1, but
/// saying what is more likely wrong than a slow service.
int NoService(const char* verb, milliseconds timeout, int domain, bool as_json) {
  return Fail(verb, "TIMEOUT",
              "no graspd found on DDS domain " + std::to_string(domain) + " within " + std::to_string(timeout.count()) +
                  " ms (none running there, or not reachable with this DDS configuration)",
              as_json, 1);
}

/// The service died (or hangs) while serving the request: as a timeout, exit 1.
int Lost(const char* verb, const grasp::ServiceLostError& e, bool as_json) {
  return Fail(verb, "SERVICE_LOST", e.what(), as_json, 1);
}

/// A refusal: status name and the service's message. Exit 2 when the request
/// itself is at fault (BAD_REQUEST, UNKNOWN_OBJECT: the same request will fail
/// again), 1 when it may succeed later (BUSY, DEADLINE_EXCEEDED, SHUTTING_DOWN,
/// INTERNAL_ERROR).
int Refused(const char* verb, grasp::ReplyStatus status, const std::string& message, bool as_json) {
  const std::string name(grasp::ToString(status));
  const bool bad_input = status == grasp::ReplyStatus::kBadRequest || status == grasp::ReplyStatus::kUnknownObject;
  return Fail(verb, name, "graspd answered " + name + ": " + message, as_json, bad_input ? 2 : 1);
}

json ObjectInfoToJson(const grasp::ObjectInfo& info) {
  json j = grasp::ObjectReportToJson(info.report);
  j["object_id"] = grasp::dds::ToHex(info.object_id);
  j["service_id"] = grasp::dds::ToHex(info.service_id);
  j["sample_count"] = info.sample_count;
  j["revision"] = info.revision;
  return j;
}

std::string FormatVector(const Eigen::Vector3d& v, int precision = 4) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(precision);
  out << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return out.str();
}

// `service`: name the holding service (several services on the domain). Every
// text is escaped: a catalogue may come from any participant on the domain.
void PrintObject(const grasp::ObjectInfo& info, bool service) {
  const grasp::ObjectReport& r = info.report;
  using grasp::EscapeControls;
  std::cout << EscapeControls(r.name) << "  [" << EscapeControls(r.kind) << "]  source " << EscapeControls(r.source);
  if (service) std::cout << "  on graspd " << grasp::dds::ToHex(info.service_id);
  std::cout << "\n"
            << "  triangles " << r.triangles << " (degenerate dropped " << r.degenerate_triangles_dropped
            << "), samples " << info.sample_count << ", area " << r.area << " m^2, volume " << r.volume
            << " m^3\n"
            << "  watertight " << (r.watertight ? "yes" : "no") << ", manifold " << (r.manifold ? "yes" : "no")
            << ", centroid (" << EscapeControls(r.centroid_kind) << ") " << FormatVector(r.p_OCentroid) << " m, L "
            << r.characteristic_length << " m\n"
            << "  bbox " << FormatVector(r.bbox_min_O) << " .. " << FormatVector(r.bbox_max_O) << " m\n";
  for (const std::string& w : r.warnings) std::cout << "  warning: " << EscapeControls(w) << "\n";
}

}  // namespace

int RunPlanOnline(Args args) {
  if (WantsHelp(args, kPlanHelp, true)) return 0;
  const ArgParser parser(args,
                         {"object", "mu", "candidates", "time-ms", "top", "seed", "method", "workspace", "fingers",
                          "threads", "cone-edges", "deadline-ms", "domain", "timeout-ms"},
                         {"json", "wait-through-restart", "classify-all"}, LocalOnlyPlanOptions());
  const std::optional<std::string> object = parser.String("object");
  if (!object || object->empty()) throw UsageError{"option --object NAME is required (a catalogue name)"};
  const std::optional<double> mu = parser.Double("mu");
  if (!mu) throw UsageError{"option --mu X is required"};
  const bool as_json = parser.Has("json");
  const milliseconds timeout = TimeoutOf(parser, kDefaultPlanTimeoutMs);

  grasp::PlanCall call;
  call.object = *object;
  grasp::PlanRequest& r = call.request;
  // Values are the service's to judge (and name, exit 2); only what cannot be
  // represented on the wire is a usage error here.
  r.mu = *mu;
  r.max_sets = parser.Int("candidates").value_or(kDefaultSets);
  if (const std::optional<double> time_ms = parser.Double("time-ms")) {
    // As --local: 0 would mean "no budget" on the wire, a negative one nothing.
    if (!(*time_ms > 0.0)) {
      throw UsageError{"option --time-ms must be > 0, got " + grasp::internal::FormatNumber(*time_ms)};
    }
    r.time_budget_ms = *time_ms;
  }
  // Values that do not fit the wire's 32-bit fields are refused here, not wrapped
  // (--top 4294967297 became 1).
  const auto int32_option = [&parser](const char* name, int fallback) {
    const std::optional<std::int64_t> value = parser.Int(name);
    if (!value) return fallback;
    if (*value < std::numeric_limits<std::int32_t>::min() || *value > std::numeric_limits<std::int32_t>::max()) {
      throw UsageError{"option --" + std::string(name) + " " + std::to_string(*value) + " does not fit 32 bits"};
    }
    return static_cast<int>(*value);
  };
  r.top_k = int32_option("top", r.top_k);
  // Ignored here (graspd sizes its pool), but held to --local's range, so that a
  // command line that plans online also plans locally.
  ThreadsOption(parser, 1);
  r.classify_all = parser.Has("classify-all");
  if (const std::optional<std::int64_t> seed = parser.Int("seed")) {
    if (*seed < 0) throw UsageError{"option --seed must be >= 0, got " + std::to_string(*seed)};
    r.seed = static_cast<std::uint64_t>(*seed);
  }
  r.method = ParseOption(parser, "method", grasp::ParseMethod).value_or(r.method);
  r.exact.cone_edges = int32_option("cone-edges", 0);
  call.deadline_ms = parser.Double("deadline-ms").value_or(0.0);  // 0: graspd's default
  if (parser.Has("deadline-ms") && !(call.deadline_ms > 0.0)) {
    throw UsageError{"option --deadline-ms must be > 0 (leave it out for graspd's default), got " +
                     grasp::internal::FormatNumber(call.deadline_ms)};
  }
  if (const std::optional<std::string> path = parser.String("workspace")) {
    if (parser.Has("fingers")) {
      throw UsageError{"options --workspace and --fingers exclude each other (the workspace lists the fingers)"};
    }
    const grasp::Workspace ws = grasp::ParseWorkspaceText(ReadFile(*path, "workspace file"), *path);
    r.X_PO = ws.X_PO;
    r.fingers = ws.fingers;
  } else {
    const std::int64_t fingers = parser.Int("fingers").value_or(4);
    if (fingers < grasp::kMinFingers || fingers > grasp::kMaxFingers) {
      throw UsageError{"option --fingers must be in 2..5, got " + std::to_string(fingers)};
    }
    r.fingers = grasp::MakeUnconstrainedFingers(static_cast<int>(fingers));
  }

  const auto start = std::chrono::steady_clock::now();
  const auto left = [&] {
    return std::max(milliseconds(1),
                    timeout - std::chrono::duration_cast<milliseconds>(std::chrono::steady_clock::now() - start));
  };
  const grasp::ClientOptions options = ClientOptionsOf(parser);
  grasp::Client client(options);
  // As plan --local, a time budget alone means "as many sets as time allows":
  // here as many as the serving service accepts. Without --candidates its
  // default is lowered to a smaller limit of the service: a default is no
  // demand to refuse.
  const std::int64_t asked_sets = r.max_sets;
  call.set_limit = parser.Has("candidates")   ? grasp::PlanCall::SetLimit::kAsSet
                   : parser.Has("time-ms")    ? grasp::PlanCall::SetLimit::kLimit
                                              : grasp::PlanCall::SetLimit::kAtMostLimit;
  grasp::PlanReply reply;
  try {
    reply = client.Plan(call, left());
  } catch (const grasp::ServiceLostError& e) {
    return Lost("plan", e, parser.Has("json"));
  } catch (const grasp::TimeoutError&) {
    return TimedOut("plan", timeout, options.domain_id, parser.Has("json"));
  }
  if (reply.status != grasp::ReplyStatus::kOk) return Refused("plan", reply.status, reply.message, as_json);
  r.max_sets = reply.max_sets;  // as sent (see PlanCall::set_limit)

  // The object's report comes from the catalogue, as plan --local prints its own:
  // the entry of the service that answered (with several services on a domain,
  // one name may be loaded on more than one) if it is still the object planned
  // on. A name unloaded or reloaded while the plan ran is another object, or
  // none: a reloaded name's report was shown for grasps on the old object. Then
  // only the reply's centroid and L are known, and a warning says so.
  grasp::ObjectReport report;
  report.name = *object;
  bool planned_entry = false;
  for (const grasp::ObjectInfo& info : client.Objects(std::min(left(), milliseconds(2000)))) {
    // Revisions count each service's loads: with the answering service unknown,
    // the object's own centroid and L must agree too.
    const bool same_service =
        reply.service_id == grasp::Id16{}
            ? info.report.p_OCentroid == reply.object.p_OCentroid &&
                  info.report.characteristic_length == reply.object.characteristic_length
            : info.service_id == reply.service_id;
    if (info.report.name != *object || !same_service || info.revision != reply.object.revision) continue;
    report = info.report;
    planned_entry = true;
    break;
  }
  if (!planned_entry) {
    // The table's "(kind)": what is known instead.
    report.kind = "revision " + std::to_string(reply.object.revision) + ", not in the catalogue as read";
    report.warnings.push_back("the catalogue no longer holds the object this plan ran on ('" + *object +
                              "' was unloaded or reloaded meanwhile, or its entry was not received): "
                              "only its centroid and L are shown, from the reply");
  }
  report.p_OCentroid = reply.object.p_OCentroid;  // the reply's own: right whatever the catalogue holds
  report.characteristic_length = reply.object.characteristic_length;
  if (as_json) {
    json out = grasp::PlanResultToJson(reply.result, report);
    out["object"]["revision"] = reply.object.revision;
    if (!planned_entry) {
      // Only what the reply says: a default kind, volume or watertightness would read as data.
      const json& o = out["object"];
      out["object"] = json{{"name", o["name"]},
                           {"centroid", o["centroid"]},
                           {"characteristic_length", o["characteristic_length"]},
                           {"revision", o["revision"]},
                           {"warnings", o["warnings"]}};
    }
    out["request"] = PlanRequestToJson(r);
    out["request"]["deadline_ms"] = call.deadline_ms;
    out["service"] = {{"status", "OK"}, {"queue_ms", reply.queue_ms}, {"service_ms", reply.service_ms},
                      {"domain", options.domain_id},
                      {"service_id", reply.service_id == grasp::Id16{} ? json(nullptr) : json(grasp::dds::ToHex(reply.service_id))}};
    std::cout << grasp::internal::DumpJson(out, 2) << "\n";
  } else {
    // graspd's own times close the line.
    char times[96];
    std::snprintf(times, sizeof(times), "; graspd queue %.2f, receipt to reply %.2f", reply.queue_ms,
                  reply.service_ms);
    PrintPlanTable(report, call.request, reply.result, {"on graspd", times});
    if (call.set_limit == grasp::PlanCall::SetLimit::kAtMostLimit && r.max_sets < asked_sets) {
      std::printf("note: %lld sets, graspd's limit (max_sets), not the default %lld of --candidates\n",
                  static_cast<long long>(r.max_sets), static_cast<long long>(asked_sets));
    }
  }
  return 0;
}

int RunObjects(Args args) {
  if (WantsHelp(args, kObjectsHelp, false)) return 0;
  const ArgParser parser(args, {"domain", "timeout-ms"}, {"json"});
  const milliseconds timeout = TimeoutOf(parser, kDefaultTimeoutMs);
  const grasp::ClientOptions options = ClientOptionsOf(parser);
  grasp::Client client(options);
  const auto start = std::chrono::steady_clock::now();
  // A live service is needed to tell "no objects" from "nobody there".
  if (!client.WaitForService(timeout)) return NoService("objects", timeout, options.domain_id, parser.Has("json"));
  const milliseconds left = std::max(milliseconds(1), timeout - std::chrono::duration_cast<milliseconds>(
                                                                    std::chrono::steady_clock::now() - start));
  const std::vector<grasp::ObjectInfo> objects = client.Objects(left);
  if (parser.Has("json")) {
    json list = json::array();
    for (const grasp::ObjectInfo& info : objects) list.push_back(ObjectInfoToJson(info));
    std::cout << grasp::internal::DumpJson(json{{"objects", list}}, 2) << "\n";
    return 0;
  }
  if (objects.empty()) std::cout << "no objects loaded\n";
  const bool several = std::any_of(objects.begin(), objects.end(), [&](const grasp::ObjectInfo& info) {
    return info.service_id != objects.front().service_id;
  });
  for (const grasp::ObjectInfo& info : objects) PrintObject(info, several);
  return 0;
}

int RunLoad(Args args) {
  if (WantsHelp(args, kLoadHelp, true)) return 0;
  const ArgParser parser(args,
                         {"name", "file", "mesh", "primitive", "unit", "format", "samples", "sample-seed", "domain",
                          "timeout-ms"},
                         {"json", "wait-through-restart"});
  const std::optional<std::string> name = parser.String("name");
  if (!name) throw UsageError{"option --name NAME is required"};
  if (name->empty()) throw UsageError{"option --name: an object name must not be empty"};
  const int sources = static_cast<int>(parser.Has("file")) + static_cast<int>(parser.Has("mesh")) +
                      static_cast<int>(parser.Has("primitive"));
  if (sources != 1) throw UsageError{"give exactly one of --file PATH, --mesh LOCAL_FILE, --primitive SPEC"};
  // graspd ignores what does not apply to the source: a primitive given
  // "--unit mm" would silently stay in metres.
  if (parser.Has("primitive") && parser.Has("unit")) {
    throw UsageError{"option --unit applies to mesh files (--file, --mesh); primitive dimensions are metres"};
  }
  if (!parser.Has("mesh") && parser.Has("format")) {
    throw UsageError{parser.Has("file") ? "option --format applies to --mesh only: graspd tells a --file's format "
                                          "from its name and content"
                                        : "option --format applies to --mesh only: a primitive is not a file"};
  }
  grasp::ObjectCall call;
  call.name = *name;
  call.unit = ParseOption(parser, "unit", grasp::ParseLengthUnit).value_or(call.unit);
  const std::int64_t samples = parser.Int("samples").value_or(0);
  if (samples < 0 || samples > INT32_MAX) throw UsageError{"option --samples must be in 0..2^31-1, got " + std::to_string(samples)};
  call.sample_count = static_cast<int>(samples);
  // As plan --local: a negative seed would be cast to a huge one.
  const std::int64_t sample_seed = parser.Int("sample-seed").value_or(0);
  if (sample_seed < 0) throw UsageError{"option --sample-seed must be >= 0, got " + std::to_string(sample_seed)};
  call.sample_seed = static_cast<std::uint64_t>(sample_seed);
  if (const std::optional<std::string> file = parser.String("file")) {
    call.operation = grasp::ObjectCall::Operation::kLoadFile;
    call.source = *file;
  } else if (const std::optional<std::string> mesh = parser.String("mesh")) {
    call.operation = grasp::ObjectCall::Operation::kLoadMesh;
    call.mesh_bytes = ReadFile(*mesh, "mesh file");
    std::string format = parser.String("format").value_or("");
    if (format.empty()) {
      const std::size_t dot = mesh->find_last_of('.');
      if (dot == std::string::npos || dot + 1 == mesh->size()) {
        throw UsageError{"cannot tell the format of '" + *mesh + "': give --format EXT"};
      }
      format = mesh->substr(dot + 1);
    }
    call.format_hint = format;
    call.source = *mesh;
  } else {
    call.operation = grasp::ObjectCall::Operation::kLoadPrimitive;
    call.source = *parser.String("primitive");
  }
  const milliseconds timeout = TimeoutOf(parser, kDefaultLoadTimeoutMs);
  const grasp::ClientOptions options = ClientOptionsOf(parser);
  grasp::Client client(options);
  grasp::ObjectReply reply;
  try {
    reply = client.Object(call, timeout);
  } catch (const grasp::ServiceLostError& e) {
    return Lost("load", e, parser.Has("json"));
  } catch (const grasp::TimeoutError&) {
    // graspd skips what is still queued once this client has gone, but a load it
    // has started ends, and its object appears (said only when a graspd is there).
    const bool seen = !client.Services(milliseconds(0)).empty();
    return TimedOut("load", timeout, options.domain_id, parser.Has("json"),
                    seen ? "; a load graspd had started, or starts within 1 s, may still complete: see "
                           "graspctl objects"
                         : "");
  }
  const bool as_json = parser.Has("json");
  if (reply.status != grasp::ReplyStatus::kOk) {
    // graspd knows an upload only as "<memory>.EXT": name the file that was sent.
    const bool about_mesh = call.operation == grasp::ObjectCall::Operation::kLoadMesh &&
                            (reply.status == grasp::ReplyStatus::kBadRequest ||
                             reply.status == grasp::ReplyStatus::kInternalError);
    const std::string message = about_mesh ? NameUploadedFile(reply.message, call.source) : reply.message;
    return Refused("load", reply.status, message, as_json);
  }
  if (as_json) {
    std::cout << grasp::internal::DumpJson(json{{"status", "OK"}, {"object", ObjectInfoToJson(reply.object)}}, 2) << "\n";
  } else {
    std::cout << "loaded ";
    PrintObject(reply.object, false);
  }
  return 0;
}

int RunUnload(Args args) {
  if (WantsHelp(args, kUnloadHelp, true)) return 0;
  const ArgParser parser(args, {"name", "domain", "timeout-ms"}, {"json", "wait-through-restart"});
  const std::optional<std::string> name = parser.String("name");
  if (!name) throw UsageError{"option --name NAME is required"};
  if (name->empty()) throw UsageError{"option --name: an object name must not be empty"};
  const milliseconds timeout = TimeoutOf(parser, kDefaultTimeoutMs);
  const grasp::ClientOptions options = ClientOptionsOf(parser);
  grasp::Client client(options);
  grasp::ObjectReply reply;
  try {
    reply = client.Unload(*name, timeout);
  } catch (const grasp::ServiceLostError& e) {
    return Lost("unload", e, parser.Has("json"));
  } catch (const grasp::TimeoutError&) {
    return TimedOut("unload", timeout, options.domain_id, parser.Has("json"));
  }
  const bool as_json = parser.Has("json");
  if (reply.status != grasp::ReplyStatus::kOk) return Refused("unload", reply.status, reply.message, as_json);
  if (as_json) {
    std::cout << grasp::internal::DumpJson(json{{"status", "OK"}, {"name", *name}, {"object_id", grasp::dds::ToHex(reply.object.object_id)}}, 2) << "\n";
  } else {
    std::cout << "unloaded " << grasp::EscapeControls(*name) << "\n";
  }
  return 0;
}

int RunStatus(Args args) {
  if (WantsHelp(args, kStatusHelp, false)) return 0;
  const ArgParser parser(args, {"domain", "timeout-ms"}, {"json"});
  const milliseconds timeout = TimeoutOf(parser, kDefaultTimeoutMs);
  const grasp::ClientOptions options = ClientOptionsOf(parser);
  grasp::Client client(options);
  const std::vector<grasp::ServiceInfo> services = client.Services(timeout);
  if (services.empty()) return NoService("status", timeout, options.domain_id, parser.Has("json"));
  if (parser.Has("json")) {
    json list = json::array();
    for (const grasp::ServiceInfo& s : services) {
      const grasp::ServiceLimits& l = s.limits;
      list.push_back({{"service_id", grasp::dds::ToHex(s.service_id)},
                      {"version", s.version},
                      {"state", s.shutting_down ? "shutting_down" : "running"},
                      {"objects", s.objects},
                      {"workers", s.workers},
                      {"queue_depth", s.queue_depth},
                      {"queue_capacity", s.queue_capacity},
                      {"plan_queue_depth", s.plan_queue_depth},
                      {"in_flight", s.in_flight},
                      {"requests_served", s.requests_served},
                      {"errors", s.errors},
                      {"busy_rejections", s.busy_rejections},
                      {"uptime_s", s.uptime_s},
                      {"lease_ms", s.lease_ms},
                      {"limits",
                       {{"max_sets", l.max_sets},
                        {"max_time_budget_ms", l.max_time_budget_ms},
                        {"default_deadline_ms", l.default_deadline_ms},
                        {"max_deadline_ms", l.max_deadline_ms},
                        {"max_top_k", l.max_top_k},
                        {"max_mesh_bytes", l.max_mesh_bytes},
                        {"max_objects", l.max_objects}}}});
    }
    std::cout << grasp::internal::DumpJson(json{{"services", list}}, 2) << "\n";
    return 0;
  }
  for (const grasp::ServiceInfo& s : services) {
    const grasp::ServiceLimits& l = s.limits;
    std::cout << "graspd " << grasp::EscapeControls(s.version) << " (" << grasp::dds::ToHex(s.service_id) << ") "
              << (s.shutting_down ? "shutting down" : "running") << ", up " << s.uptime_s << " s\n"
              << "  objects " << s.objects << ", workers " << s.workers << ", queue " << s.queue_depth << "/"
              << s.queue_capacity << " (plans " << s.plan_queue_depth << "/" << s.queue_capacity / 2
              << "), in flight " << s.in_flight << "\n"
              << "  served " << s.requests_served << ", errors " << s.errors << " (busy " << s.busy_rejections
              << "), liveliness lease " << s.lease_ms << " ms\n"
              << "  limits: sets " << l.max_sets << ", time budget " << l.max_time_budget_ms << " ms, deadline "
              << l.default_deadline_ms << " ms (max " << l.max_deadline_ms << "), top " << l.max_top_k
              << ", mesh " << l.max_mesh_bytes << " bytes, objects " << l.max_objects << "\n";
  }
  return 0;
}

#else  // built without the DDS client library

namespace {
int Unavailable(const char* verb) {
  std::cerr << "graspctl " << verb << ": the DDS client is not built into this graspctl\n";
  return 1;
}
}  // namespace

int RunPlanOnline(Args) { return Unavailable("plan"); }
int RunObjects(Args) { return Unavailable("objects"); }
int RunLoad(Args) { return Unavailable("load"); }
int RunUnload(Args) { return Unavailable("unload"); }
int RunStatus(Args) { return Unavailable("status"); }

#endif

}  // namespace graspctl
