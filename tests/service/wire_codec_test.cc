// The wire codec: round trips, and refusal of samples a foreign writer may send
// out of bounds.
#include "grasp/wire_codec.h"
#include "grasp/dds_entities.h"

#include <atomic>
#include <cmath>
#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "expect_invalid.h"

namespace grasp::wire {
namespace {

constexpr double kTol = 1e-12;

Id16 SomeId(std::uint8_t base) {
  Id16 id{};
  for (std::size_t i = 0; i < id.size(); ++i) id[i] = static_cast<std::uint8_t>(base + i);
  return id;
}

PlanCall RandomCall(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  PlanCall call;
  call.object = "mug";
  const Eigen::Quaterniond q = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
  call.request.X_PO = Eigen::Isometry3d::Identity();
  call.request.X_PO.linear() = q.toRotationMatrix();
  call.request.X_PO.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
  const char* names[] = {"thumb", "index", "middle", "ring"};
  for (int f = 0; f < 4; ++f) {
    FingerRegion region;
    region.finger = names[f];
    region.shape = static_cast<FingerRegion::Shape>(f % 3);
    region.box_min_P = Eigen::Vector3d(u(rng), u(rng), u(rng));
    region.box_max_P = region.box_min_P + Eigen::Vector3d::Constant(0.5);
    region.center_P = Eigen::Vector3d(u(rng), u(rng), u(rng));
    region.radius = 0.1 + std::abs(u(rng));
    region.has_approach = f % 2 == 0;
    region.approach_P = Eigen::Vector3d(u(rng), u(rng), 1.0).normalized();
    region.approach_angle = 0.5;
    call.request.fingers.push_back(region);
  }
  call.request.mu = 0.3 + std::abs(u(rng));
  call.request.max_sets = 1234;
  call.request.time_budget_ms = 55.5;
  call.request.top_k = 7;
  call.request.seed = rng();
  call.request.method = Method::kGeometric;
  call.request.exact.cone_edges = 8;
  call.request.exact.characteristic_length = 0.07;
  call.request.classify_all = rng() % 2 == 0;
  call.deadline_ms = 900;
  return call;
}

TEST(WireCodec, PlanRequestRoundTripsAgainstTheInput) {
  std::mt19937_64 rng(42);
  for (int trial = 0; trial < 50; ++trial) {
    const PlanCall in = RandomCall(rng);
    const PlanRequestEncoder encoder(SomeId(3), 77 + trial, in);
    EXPECT_EQ(ToId16(encoder.sample().client_id), SomeId(3));
    EXPECT_EQ(encoder.sample().request_id, static_cast<std::uint64_t>(77 + trial));
    const PlanCall out = DecodePlanRequest(encoder.sample());
    EXPECT_EQ(out.object, in.object);
    EXPECT_TRUE(out.request.X_PO.matrix().isApprox(in.request.X_PO.matrix(), kTol));
    ASSERT_EQ(out.request.fingers.size(), in.request.fingers.size());
    for (std::size_t f = 0; f < in.request.fingers.size(); ++f) {
      const FingerRegion& a = in.request.fingers[f];
      const FingerRegion& b = out.request.fingers[f];
      EXPECT_EQ(b.finger, a.finger);
      EXPECT_EQ(b.shape, a.shape);
      EXPECT_EQ(b.box_min_P, a.box_min_P);
      EXPECT_EQ(b.box_max_P, a.box_max_P);
      EXPECT_EQ(b.center_P, a.center_P);
      EXPECT_EQ(b.radius, a.radius);
      EXPECT_EQ(b.has_approach, a.has_approach);
      EXPECT_EQ(b.approach_P, a.approach_P);
      EXPECT_EQ(b.approach_angle, a.approach_angle);
    }
    EXPECT_EQ(out.request.mu, in.request.mu);
    EXPECT_EQ(out.request.max_sets, in.request.max_sets);
    EXPECT_EQ(out.request.time_budget_ms, in.request.time_budget_ms);
    EXPECT_EQ(out.request.top_k, in.request.top_k);
    EXPECT_EQ(out.request.seed, in.request.seed);
    EXPECT_EQ(out.request.method, in.request.method);
    EXPECT_EQ(out.request.exact.cone_edges, in.request.exact.cone_edges);
    EXPECT_EQ(out.request.exact.characteristic_length, in.request.exact.characteristic_length);
    EXPECT_EQ(out.request.classify_all, in.request.classify_all);
    EXPECT_EQ(out.request.threads, 1);
    EXPECT_EQ(out.deadline_ms, in.deadline_ms);
  }
}

TEST(WireCodec, PlanReplyRoundTrips) {
  PlanReply in;
  in.status = ReplyStatus::kOk;
  in.message = "";
  for (int g = 0; g < 3; ++g) {
    PlannedGrasp grasp;
    grasp.rank = g + 1;
    grasp.epsilon = 0.1 * g;
    grasp.min_mu = 0.2 + g;
    grasp.geometric = g == 1;
    grasp.set = 1000 + g;
    for (int c = 0; c < 4; ++c) {
      PlannedContact contact;
      contact.finger = "f" + std::to_string(c);
      contact.p_OC = Eigen::Vector3d(g, c, 1);
      contact.n_O = Eigen::Vector3d(c, 1, g).normalized();  // every field distinct, so a swap shows
      contact.p_PC = Eigen::Vector3d(c, g, 2);
      contact.n_P = Eigen::Vector3d(1, c, g).normalized();
      contact.triangle = c - 1;
      contact.sample = 10 * g + c;
      grasp.contacts.push_back(contact);
    }
    in.result.grasps.push_back(grasp);
  }
  in.result.stats.sets = 100;
  in.result.stats.exact = 9;
  in.result.stats.unverified = 13;
  in.result.stats.cheap_rejected = 40;
  in.result.stats.force_closure = 11;
  in.result.stats.epsilons = 7;
  in.result.stats.total_ms = 12.5;
  // The flags differ from each other and from their defaults, so a swap shows.
  in.result.stats.exhaustive = true;
  in.result.stats.distinct_sets = 100;
  in.result.stats.search_cut = false;
  in.result.stats.limit_cut = true;
  in.queue_ms = 3;
  in.service_ms = 20;
  in.object.revision = 0x1234567890abcdefULL;
  in.object.p_OCentroid = Eigen::Vector3d(0.01, -0.02, 0.03);
  in.object.characteristic_length = 0.125;
  const PlanReplyEncoder encoder(SomeId(9), 5, in);
  const PlanReply out = DecodePlanReply(encoder.sample());
  EXPECT_EQ(out.status, in.status);
  ASSERT_EQ(out.result.grasps.size(), 3u);
  for (std::size_t g = 0; g < 3; ++g) {
    EXPECT_EQ(out.result.grasps[g].rank, in.result.grasps[g].rank);
    EXPECT_EQ(out.result.grasps[g].epsilon, in.result.grasps[g].epsilon);
    EXPECT_EQ(out.result.grasps[g].min_mu, in.result.grasps[g].min_mu);
    EXPECT_EQ(out.result.grasps[g].geometric, in.result.grasps[g].geometric);
    EXPECT_EQ(out.result.grasps[g].set, in.result.grasps[g].set);
    ASSERT_EQ(out.result.grasps[g].contacts.size(), 4u);
    for (std::size_t c = 0; c < 4; ++c) {
      EXPECT_EQ(out.result.grasps[g].contacts[c].finger, in.result.grasps[g].contacts[c].finger);
      EXPECT_EQ(out.result.grasps[g].contacts[c].p_OC, in.result.grasps[g].contacts[c].p_OC);
      EXPECT_EQ(out.result.grasps[g].contacts[c].n_O, in.result.grasps[g].contacts[c].n_O);
      EXPECT_EQ(out.result.grasps[g].contacts[c].p_PC, in.result.grasps[g].contacts[c].p_PC);
      EXPECT_EQ(out.result.grasps[g].contacts[c].n_P, in.result.grasps[g].contacts[c].n_P);
      EXPECT_EQ(out.result.grasps[g].contacts[c].triangle, in.result.grasps[g].contacts[c].triangle);
      EXPECT_EQ(out.result.grasps[g].contacts[c].sample, in.result.grasps[g].contacts[c].sample);
    }
  }
  EXPECT_EQ(out.result.stats.sets, 100);
  EXPECT_EQ(out.result.stats.exact, 9);
  EXPECT_EQ(out.result.stats.unverified, 13);
  EXPECT_EQ(out.result.stats.cheap_rejected, 40);
  EXPECT_EQ(out.result.stats.force_closure, 11);
  EXPECT_EQ(out.result.stats.epsilons, 7);
  EXPECT_EQ(out.result.stats.total_ms, 12.5);
  EXPECT_TRUE(out.result.stats.exhaustive);
  EXPECT_EQ(out.result.stats.distinct_sets, 100);
  EXPECT_FALSE(out.result.stats.search_cut);
  EXPECT_TRUE(out.result.stats.limit_cut);
  EXPECT_EQ(out.message, in.message);
  EXPECT_EQ(out.queue_ms, 3);
  EXPECT_EQ(out.service_ms, 20);
  EXPECT_EQ(out.object.revision, in.object.revision);
  EXPECT_EQ(out.object.p_OCentroid, in.object.p_OCentroid);
  EXPECT_EQ(out.object.characteristic_length, 0.125);
}

TEST(WireCodec, LongMessagesAreCutAtTheBound) {
  PlanReply in;
  in.status = ReplyStatus::kBadRequest;
  in.message = std::string(5000, 'x');
  const PlanReplyEncoder encoder(SomeId(1), 1, in);
  EXPECT_EQ(DecodePlanReply(encoder.sample()).message.size(), static_cast<std::size_t>(graspd_MAX_MESSAGE_LENGTH));
}

TEST(WireCodec, EncoderRefusesNamesOverTheirBound) {
  PlanCall call;
  call.object = std::string(129, 'a');
  try {
    const PlanRequestEncoder encoder(SomeId(0), 1, call);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("object_name is 129 bytes long, more than the limit of 128"),
              std::string::npos)
        << e.what();
  }
  call.object = "ok";
  call.request.fingers.resize(6);
  grasp::testing::ExpectInvalid([&] { PlanRequestEncoder(SomeId(0), 1, call); }, "fingers: 6 fingers, more than the limit of 5");
}

// What the wire cannot carry is refused, not silently changed: an X_PO that is
// not a rotation (Eigen would make a unit quaternion of it, often the identity,
// and graspd would plan in that frame) and the fields that are not sent.
TEST(WireCodec, EncoderRefusesWhatTheWireCannotCarry) {
  const auto error_of = [](const PlanCall& call) -> std::string {
    try {
      const PlanRequestEncoder encoder(SomeId(0), 1, call);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  std::mt19937_64 rng(5);
  const PlanCall good = RandomCall(rng);
  EXPECT_EQ(error_of(good), "");
  const Eigen::Matrix3d R = good.request.X_PO.linear();
  const Eigen::Matrix3d bad_linear[] = {
      Eigen::Vector3d(1.2, 0.9, 0.9).asDiagonal(),        // scaled
      Eigen::Vector3d(2.0, 2.0, -1.0).asDiagonal(),       // scaled and mirrored
      Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal(),       // mirrored
      R * 1.0004,                                         // a rotation times a scale
      (Eigen::Matrix3d() << 1, 0.3, 0, 0.3, 1, 0, 0, 0, 1).finished(),  // sheared
  };
  for (const Eigen::Matrix3d& linear : bad_linear) {
    PlanCall call = good;
    call.request.X_PO.linear() = linear;
    const std::string error = error_of(call);
    EXPECT_NE(error.find("X_PO rotation is not a rotation"), std::string::npos) << linear << "\n" << error;
  }
  PlanCall call = good;
  call.request.hard_limit_ms = 5.0;
  EXPECT_NE(error_of(call).find("hard_limit_ms 5 is not sent to graspd"), std::string::npos) << error_of(call);
  call = good;
  std::atomic<bool> cancel{false};
  call.request.cancel = &cancel;
  EXPECT_NE(error_of(call).find("cancel is in-process only"), std::string::npos) << error_of(call);
  call = good;
  call.request.geometric.coplanar_tolerance = -1.0;
  EXPECT_NE(error_of(call).find("geometric options are not sent"), std::string::npos) << error_of(call);
  call = good;
  call.request.threads = 7;  // ignored, as documented: the service sizes its pool
  EXPECT_EQ(error_of(call), "");
}

// A foreign writer's samples are checked on receipt.
class ForeignSample : public ::testing::Test {
 protected:
  void SetUp() override {
    std::mt19937_64 rng(7);
    call_ = RandomCall(rng);
    encoder_ = std::make_unique<PlanRequestEncoder>(SomeId(2), 1, call_);
    sample_ = encoder_->sample();
  }
  std::string DecodeError() {
    try {
      DecodePlanRequest(sample_);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  }
  PlanCall call_;
  std::unique_ptr<PlanRequestEncoder> encoder_;
  graspd_PlanRequest sample_{};
};

TEST_F(ForeignSample, UnterminatedStringIsRefused) {
  std::memset(sample_.object_name, 'a', sizeof sample_.object_name);
  EXPECT_NE(DecodeError().find("object_name is not terminated within its bound of 128"), std::string::npos)
      << DecodeError();
}

TEST_F(ForeignSample, SequenceOverItsBoundIsRefused) {
  sample_.fingers._length = 6;
  EXPECT_NE(DecodeError().find("fingers has 6 elements, more than the limit of 5"), std::string::npos)
      << DecodeError();
}

TEST_F(ForeignSample, EnumOutOfRangeIsRefused) {
  sample_.method = static_cast<graspd_PlanMethod>(7);
  EXPECT_NE(DecodeError().find("method has the unknown value 7"), std::string::npos) << DecodeError();
}

TEST_F(ForeignSample, NonUnitQuaternionIsRefusedNamingThePose) {
  sample_.X_PO.qw = 2.0;
  sample_.X_PO.qx = sample_.X_PO.qy = sample_.X_PO.qz = 0.0;
  EXPECT_NE(DecodeError().find("X_PO quaternion"), std::string::npos) << DecodeError();
  EXPECT_NE(DecodeError().find("has norm 2"), std::string::npos) << DecodeError();
  // Huge values come back short (std::to_string wrote 1e200 with 200 digits).
  sample_.X_PO.qw = 1e200;
  EXPECT_NE(DecodeError().find("(w, x, y, z) = (1e+200, 0, 0, 0) has norm 1e+200, not 1"), std::string::npos)
      << DecodeError();
  // Within the tolerance is accepted.
  sample_.X_PO.qw = 1.0 + 0.5 * kQuaternionNormTolerance;
  EXPECT_EQ(DecodeError(), "");
}

TEST(WireCodec, ObjectInfoRoundTripsWithWarnings) {
  ObjectInfo in;
  in.service_id.fill(0x42);
  in.object_id = ObjectIdOf(in.service_id, "mug");
  in.report.name = "mug";
  in.report.source = "cups/mug.stl";
  in.report.kind = "mesh";
  in.report.triangles = 1200;
  in.report.area = 0.03;
  in.report.watertight = false;
  in.report.p_OCentroid = Eigen::Vector3d(0.01, 0.02, 0.03);
  in.report.warnings = {"open mesh: 4 boundary edges", std::string(2000, 'w')};
  in.sample_count = 5000;
  in.revision = 77;
  const ObjectInfoEncoder encoder(in);
  const ObjectInfo out = DecodeObjectInfo(encoder.sample());
  EXPECT_EQ(out.object_id, in.object_id);
  EXPECT_EQ(out.service_id, in.service_id);
  EXPECT_EQ(out.report.name, "mug");
  EXPECT_EQ(out.report.source, "cups/mug.stl");
  EXPECT_EQ(out.report.triangles, 1200);
  EXPECT_FALSE(out.report.watertight);
  EXPECT_EQ(out.report.p_OCentroid, in.report.p_OCentroid);
  ASSERT_EQ(out.report.warnings.size(), 2u);
  EXPECT_EQ(out.report.warnings[0], in.report.warnings[0]);
  EXPECT_EQ(out.report.warnings[1].size(), static_cast<std::size_t>(graspd_MAX_MESSAGE_LENGTH));
  EXPECT_EQ(out.sample_count, 5000);
  EXPECT_EQ(out.revision, 77u);
}

TEST(WireCodec, ObjectRequestCarriesMeshBytesAndChecksTheUnit) {
  ObjectCall in;
  in.operation = ObjectCall::Operation::kLoadMesh;
  in.name = "part";
  in.unit = LengthUnit::kMillimetre;
  in.format_hint = "stl";
  in.mesh_bytes = std::string("solid x\0binary", 14);
  in.sample_count = 300;
  in.sample_seed = 9;
  const ObjectRequestEncoder encoder(SomeId(4), 2, in);
  const ObjectCall out = DecodeObjectRequest(encoder.sample());
  EXPECT_EQ(out.operation, in.operation);
  EXPECT_EQ(out.unit, LengthUnit::kMillimetre);
  EXPECT_EQ(out.mesh_bytes, in.mesh_bytes);
  EXPECT_EQ(out.sample_count, 300);
  EXPECT_EQ(out.sample_seed, 9u);
  graspd_ObjectRequest bad = encoder.sample();
  bad.unit = static_cast<graspd_LengthUnit>(3);
  grasp::testing::ExpectInvalid([&] { DecodeObjectRequest(bad); }, "unit has the unknown value 3");
  bad = encoder.sample();
  bad.mesh_bytes._length = graspd_MAX_MESH_BYTES + 1u;
  grasp::testing::ExpectInvalid([&] { DecodeObjectRequest(bad); }, "mesh_bytes has 16777217 elements, more than the limit of 16777216");
}

TEST(WireCodec, StatusEnumsMatchTheIdlOrder) {
  EXPECT_EQ(EncodeStatus(ReplyStatus::kOk), graspd_STATUS_OK);
  EXPECT_EQ(EncodeStatus(ReplyStatus::kBusy), graspd_STATUS_BUSY);
  EXPECT_EQ(EncodeStatus(ReplyStatus::kUnknownObject), graspd_STATUS_UNKNOWN_OBJECT);
  EXPECT_EQ(EncodeStatus(ReplyStatus::kBadRequest), graspd_STATUS_BAD_REQUEST);
  EXPECT_EQ(EncodeStatus(ReplyStatus::kDeadlineExceeded), graspd_STATUS_DEADLINE_EXCEEDED);
  EXPECT_EQ(EncodeStatus(ReplyStatus::kShuttingDown), graspd_STATUS_SHUTTING_DOWN);
  EXPECT_EQ(EncodeStatus(ReplyStatus::kInternalError), graspd_STATUS_INTERNAL_ERROR);
  grasp::testing::ExpectInvalid([] { DecodeStatus(static_cast<graspd_Status>(7)); }, "status has the unknown value 7");
  EXPECT_EQ(ToString(ReplyStatus::kDeadlineExceeded), "DEADLINE_EXCEEDED");
}

TEST(ObjectId, IsFnv1a128OfTheServiceIdAndTheName) {
  // Reference values computed independently with arbitrary-precision integers.
  const auto hex = [](const Id16& id) { return dds::ToHex(id); };
  const Id16 zero{};
  Id16 counting{};
  for (std::size_t i = 0; i < counting.size(); ++i) counting[i] = static_cast<std::uint8_t>(i + 1);
  EXPECT_EQ(hex(ObjectIdOf(zero, "")), "f1f90b7bf705b5ef1517163834145e4d");
  EXPECT_EQ(hex(ObjectIdOf(zero, "mug")), "340e76eadf782b06351daecb7f868490");
  EXPECT_EQ(hex(ObjectIdOf(counting, "mug")), "2f716fcad65e8b535913536425c1f860");
}

}  // namespace
}  // namespace grasp::wire
