// graspd's parts without DDS: model-root sandbox, reply cache, worker pool,
// configuration.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <mutex>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "grasp/dds_entities.h"
#include "model_paths.h"
#include "object_names.h"
#include "reply_cache.h"
#include "reply_instances.h"
#include "service_config.h"
#include "worker_pool.h"

namespace grasp::service {
namespace {

namespace fs = std::filesystem;

std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

class ModelRoot : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = fs::temp_directory_path() / ("graspd_paths_" + std::to_string(::getpid()));
    fs::remove_all(base_);
    fs::create_directories(base_ / "models" / "sub");
    fs::create_directories(base_ / "models-evil");
    std::ofstream(base_ / "models" / "sub" / "part.stl") << "solid x\n";
    std::ofstream(base_ / "models-evil" / "x.stl") << "solid x\n";
    std::ofstream(base_ / "secret.stl") << "solid x\n";
    fs::create_symlink(base_ / "secret.stl", base_ / "models" / "link.stl");
    fs::create_directory_symlink(base_, base_ / "models" / "up");
  }
  void TearDown() override { fs::remove_all(base_); }
  fs::path root() const { return base_ / "models"; }
  fs::path base_;
};

TEST_F(ModelRoot, AcceptsFilesInsideTheRoot) {
  EXPECT_EQ(ResolveUnderRoot(root(), "sub/part.stl"), fs::canonical(root() / "sub" / "part.stl"));
  EXPECT_EQ(ResolveUnderRoot(root(), (root() / "sub" / "part.stl").string()),
            fs::canonical(root() / "sub" / "part.stl"));
  EXPECT_EQ(ResolveUnderRoot(root(), "sub/../sub/part.stl"), fs::canonical(root() / "sub" / "part.stl"));
}

TEST_F(ModelRoot, RefusesPathsLeavingTheRoot) {
  for (const std::string& itself : {std::string("."), std::string("sub/.."), root().string(), root().string() + "/"}) {
    EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), itself); }).find("' is the model root itself, not a file"),
              std::string::npos)
        << itself;
  }
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "../secret.stl"); }).find("outside the model root"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "link.stl"); }).find("outside the model root"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "up/secret.stl"); }).find("outside the model root"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), (base_ / "models-evil" / "x.stl").string()); })
                .find("outside the model root"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "/etc/passwd"); }).find("'/etc/passwd' is outside"),
            std::string::npos);
  // Files that do not exist out there get the same answer: the host's files
  // cannot be probed.
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "../no-such.stl"); }).find("'../no-such.stl' is outside"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "/etc/no-such"); }).find("'/etc/no-such' is outside"),
            std::string::npos);
  // The root as given (not only as resolved) holds an absolute path under it.
  EXPECT_EQ(ResolveUnderRoot(root() / "up" / "models", (root() / "up" / "models" / "sub" / "part.stl").string()),
            fs::canonical(root() / "sub" / "part.stl"));
}

TEST_F(ModelRoot, RefusesMissingFilesDirectoriesAndNoRoot) {
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "nope.stl"); }).find("no such file"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot(root(), "sub"); }).find("not a regular file"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveUnderRoot("", "sub/part.stl"); }).find("no model root"), std::string::npos);
}

TEST_F(ModelRoot, ListsMeshFilesOnly) {
  std::ofstream(root() / "notes.txt") << "x";
  std::ofstream(root() / "BIG.OBJ") << "x";
  const std::vector<fs::path> files = ListMeshFiles(root());
  std::vector<std::string> names;
  for (const fs::path& f : files) names.push_back(f.filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{"BIG.OBJ", "link.stl"}));
}

// Every format assimp reads is a mesh file (as for load --file), motion capture
// is not; each file that is not is named once, and a stem's files are kept in
// sorted order (the first that loads is the object).
TEST_F(ModelRoot, ModelFolderGroupsAStemsFilesInOrderAndNamesEverySkippedFile) {
  for (const char* file : {"house.blend", "ship.x", "plant.ifc", "knight.md2", "part.amf", "walk.bvh",
                           "fence.csm", "notes.txt", "box.obj", "box.OBJ", "box.off"}) {
    std::ofstream(root() / file) << "x";
  }
  fs::create_symlink(base_ / "unmounted" / "mug.stl", root() / "mug.stl");  // a share not mounted
  const ModelFolder folder = ListModelFolder(root());
  std::vector<std::string> names;
  for (const ModelFolder::Stem& stem : folder.stems) {
    std::string line = stem.name + ":";
    for (const fs::path& f : stem.files) {
      line += ' ';
      line += f.filename().string();
    }
    names.push_back(line);
  }
  EXPECT_EQ(names, (std::vector<std::string>{"box: box.OBJ box.obj box.off", "house: house.blend",
                                             "knight: knight.md2", "link: link.stl", "part: part.amf",
                                             "plant: plant.ifc", "ship: ship.x"}));
  const std::string r = root().string();
  EXPECT_EQ(folder.skipped, (std::vector<std::string>{
                                "skipped '" + r + "/mug.stl': a symbolic link to '" + (base_ / "unmounted" / "mug.stl").string() +
                                    "', which does not exist",
                                "skipped '" + r + "/fence.csm': not a mesh format graspd reads",
                                "skipped '" + r + "/notes.txt': not a mesh format graspd reads",
                                "skipped '" + r + "/walk.bvh': not a mesh format graspd reads"}));
  EXPECT_NE(ErrorOf([&] { ListModelFolder(root() / "nope"); }).find("models folder"), std::string::npos);
}

TEST(ReplyCacheTest, NewThenInProgressThenDone) {
  ReplyCache<std::string> cache(2, 4);
  const Id16 a{1};
  std::shared_ptr<const std::string> cached;
  EXPECT_EQ(cache.Begin(a, 1, &cached), ReplyCache<std::string>::State::kNew);
  EXPECT_EQ(cache.Begin(a, 1, &cached), ReplyCache<std::string>::State::kInProgress);
  cache.Finish(a, 1, std::make_shared<const std::string>("one"));
  ASSERT_EQ(cache.Begin(a, 1, &cached), ReplyCache<std::string>::State::kDone);
  EXPECT_EQ(*cached, "one");
  // Another client's id 1 is a different request.
  EXPECT_EQ(cache.Begin(Id16{2}, 1, &cached), ReplyCache<std::string>::State::kNew);
}

// A client restarted with the same client id (a new participant, within the old
// one's lease) is a new client: its ids are new requests, and the old one's
// replies still running are not sent. Unknown participants (zero) are not checked.
TEST(ReplyCacheTest, AClientIdUsedByAnotherParticipantStartsAfresh) {
  using State = ReplyCache<std::string>::State;
  ReplyCache<std::string> cache(4, 4);
  const Id16 client{9}, first{1}, second{2};
  std::shared_ptr<const std::string> cached;
  ASSERT_EQ(cache.Begin(client, 1, &cached, first), State::kNew);
  EXPECT_TRUE(cache.Finish(client, 1, std::make_shared<const std::string>("cylinder"), first));
  ASSERT_EQ(cache.Begin(client, 2, &cached, first), State::kNew);  // still running at the restart
  ASSERT_EQ(cache.Begin(client, 1, &cached, first), State::kDone);
  EXPECT_EQ(*cached, "cylinder");
  // The new participant's id 1 is planned anew, and so is its id 2.
  EXPECT_EQ(cache.Begin(client, 1, &cached, second), State::kNew);
  EXPECT_EQ(cache.Begin(client, 2, &cached, second), State::kNew);
  // The old participant's id 2 ends: not recorded, not to be sent.
  EXPECT_FALSE(cache.Finish(client, 2, std::make_shared<const std::string>("old"), first));
  EXPECT_FALSE(cache.Forget(client, 2, first));
  EXPECT_EQ(cache.Begin(client, 2, &cached, second), State::kInProgress);
  EXPECT_TRUE(cache.Finish(client, 2, std::make_shared<const std::string>("sphere"), second));
  ASSERT_EQ(cache.Begin(client, 2, &cached, second), State::kDone);
  EXPECT_EQ(*cached, "sphere");
  // Without a known participant, retries are matched by client id alone.
  ASSERT_EQ(cache.Begin(client, 2, &cached), State::kDone);
  EXPECT_EQ(*cached, "sphere");
  EXPECT_TRUE(cache.Finish(client, 3, std::make_shared<const std::string>("box")));
}

// The old participant's requests still running keep the client from being
// dropped (else their late replies would be cached under a fresh entry and
// served to the new participant), and its retry of one of them is not run twice.
TEST(ReplyCacheTest, AReplacedParticipantsRunningRequestsStayUntilTheyEnd) {
  using State = ReplyCache<int>::State;
  ReplyCache<int> cache(4, 2);
  const Id16 client{9}, first{1}, second{2};
  std::shared_ptr<const int> cached;
  ASSERT_EQ(cache.Begin(client, 7, &cached, first), State::kNew);  // long-running
  ASSERT_EQ(cache.Begin(client, 1, &cached, second), State::kNew);
  EXPECT_TRUE(cache.Finish(client, 1, std::make_shared<const int>(1), second));
  for (std::uint8_t c = 20; c < 30; ++c) {  // many other clients: the cache holds 2
    cache.Begin(Id16{c}, 1, &cached);
    cache.Finish(Id16{c}, 1, std::make_shared<const int>(c));
  }
  EXPECT_EQ(cache.Begin(client, 1, &cached, second), State::kDone) << "the client was dropped";
  // The old participant's run ends: not recorded nor sent, and the new
  // participant's 7 is its own.
  EXPECT_FALSE(cache.Finish(client, 7, std::make_shared<const int>(-7), first));
  // ... and its in-progress entry went with it: forgotten, the client is gone
  // (an entry kept in progress for good pinned it in the cache).
  EXPECT_EQ(cache.clients(), 2);
  cache.ForgetClient(client);
  EXPECT_EQ(cache.clients(), 1) << "the old participant's entry stayed in progress";
  EXPECT_EQ(cache.Begin(client, 7, &cached, second), State::kNew);
  EXPECT_TRUE(cache.Finish(client, 7, std::make_shared<const int>(7), second));
  ASSERT_EQ(cache.Begin(client, 7, &cached, second), State::kDone);
  EXPECT_EQ(*cached, 7);
  // Two live participants on one id (against the contract): a retry of the old
  // one's running request is not run twice, and as the latest requester it gets
  // its reply.
  ReplyCache<int> shared(4, 4);
  ASSERT_EQ(shared.Begin(client, 5, &cached, first), State::kNew);
  ASSERT_EQ(shared.Begin(client, 1, &cached, second), State::kNew);
  EXPECT_EQ(shared.Begin(client, 5, &cached, first), State::kInProgress);
  EXPECT_TRUE(shared.Finish(client, 5, std::make_shared<const int>(5), first));
}

TEST(ReplyCacheTest, BoundedPerClientAndInClients) {
  ReplyCache<int> cache(2, 3);
  const Id16 a{1};
  std::shared_ptr<const int> cached;
  for (std::uint64_t id = 1; id <= 3; ++id) {
    ASSERT_EQ(cache.Begin(a, id, &cached), ReplyCache<int>::State::kNew);
    cache.Finish(a, id, std::make_shared<const int>(static_cast<int>(id)));
  }
  EXPECT_EQ(cache.Begin(a, 1, &cached), ReplyCache<int>::State::kNew);  // oldest dropped
  EXPECT_EQ(cache.Begin(a, 3, &cached), ReplyCache<int>::State::kDone);
  cache.Finish(a, 1, std::make_shared<const int>(1));
  for (std::uint8_t c = 2; c <= 5; ++c) {
    cache.Begin(Id16{c}, 1, &cached);
    cache.Finish(Id16{c}, 1, std::make_shared<const int>(c));
  }
  EXPECT_EQ(cache.clients(), 3);
  // The least recently seen went first: a, then client 2.
  EXPECT_EQ(cache.Begin(a, 3, &cached), ReplyCache<int>::State::kNew);
  EXPECT_EQ(cache.Begin(Id16{5}, 1, &cached), ReplyCache<int>::State::kDone);
}

// A client whose request is still running is never the one dropped: its retry
// would find nothing and run the request a second time (two replies).
TEST(ReplyCacheTest, NeverDropsAClientWithARequestInProgress) {
  ReplyCache<int> cache(4, 3);
  std::shared_ptr<const int> cached;
  const Id16 running{1};
  ASSERT_EQ(cache.Begin(running, 9, &cached), ReplyCache<int>::State::kNew);
  for (std::uint8_t c = 2; c <= 40; ++c) {
    ASSERT_EQ(cache.Begin(Id16{c}, 1, &cached), ReplyCache<int>::State::kNew);
    cache.Finish(Id16{c}, 1, std::make_shared<const int>(c));
  }
  EXPECT_EQ(cache.clients(), 3);
  EXPECT_EQ(cache.Begin(running, 9, &cached), ReplyCache<int>::State::kInProgress);
  cache.Finish(running, 9, std::make_shared<const int>(9));
  ASSERT_EQ(cache.Begin(running, 9, &cached), ReplyCache<int>::State::kDone);
  EXPECT_EQ(*cached, 9);
  // Clients all in progress may exceed the bound for as long as they are.
  for (std::uint8_t c = 50; c <= 55; ++c) cache.Begin(Id16{c}, 1, &cached);
  EXPECT_EQ(cache.clients(), 6);
  for (std::uint8_t c = 50; c <= 55; ++c) cache.Finish(Id16{c}, 1, std::make_shared<const int>(c));
  cache.Begin(Id16{60}, 1, &cached);
  EXPECT_EQ(cache.clients(), 3);
}

TEST(ReplyCacheTest, ForgetLetsAnIdRunAgain) {
  ReplyCache<int> cache(4, 4);
  std::shared_ptr<const int> cached;
  ASSERT_EQ(cache.Begin(Id16{1}, 7, &cached), ReplyCache<int>::State::kNew);
  cache.Forget(Id16{1}, 7);
  EXPECT_EQ(cache.Begin(Id16{1}, 7, &cached), ReplyCache<int>::State::kNew);
}

TEST(ReplyCacheTest, ForgetClientKeepsRequestsInProgress) {
  ReplyCache<int> cache(4, 4);
  std::shared_ptr<const int> cached;
  const Id16 a{1};
  ASSERT_EQ(cache.Begin(a, 1, &cached), ReplyCache<int>::State::kNew);
  cache.Finish(a, 1, std::make_shared<const int>(1));
  ASSERT_EQ(cache.Begin(a, 2, &cached), ReplyCache<int>::State::kNew);  // still running
  cache.ForgetClient(a);
  EXPECT_EQ(cache.Begin(a, 2, &cached), ReplyCache<int>::State::kInProgress);
  EXPECT_EQ(cache.Begin(a, 1, &cached), ReplyCache<int>::State::kNew);
  cache.ForgetClient(Id16{9});  // unknown: nothing happens
  EXPECT_EQ(cache.clients(), 1);
}

TEST(ReplyInstancesTest, ADepartedClientIsUnregisteredAfterItsLastReplyOnly) {
  ReplyInstances instances;
  const Id16 a{1}, b{2};
  instances.Expect(a);
  instances.Expect(a);
  EXPECT_FALSE(instances.Left(a)) << "replies are pending: not yet";
  EXPECT_TRUE(instances.Gone(a));
  EXPECT_FALSE(instances.Done(a));
  EXPECT_TRUE(instances.Done(a)) << "the last pending reply unregisters";
  EXPECT_FALSE(instances.Gone(a));
  EXPECT_EQ(instances.clients(), 0);
  // A client that stays is never unregistered, and is forgotten when idle.
  instances.Expect(b);
  EXPECT_FALSE(instances.Gone(b));
  EXPECT_FALSE(instances.Done(b));
  EXPECT_EQ(instances.clients(), 0);
  EXPECT_TRUE(instances.Left(b)) << "no reply pending: unregister at once";
  EXPECT_FALSE(instances.Done(Id16{9})) << "unbalanced Done() is harmless";
}

// How long ago a client left decides whether its queued requests still run;
// a retry from it (no reply of its own) brings it back.
TEST(ReplyInstancesTest, GoneForCountsFromTheLeaveAndARetryBringsTheClientBack) {
  ReplyInstances instances;
  const Id16 a{1};
  EXPECT_LT(instances.GoneFor(a), std::chrono::steady_clock::duration::zero()) << "unknown: not gone";
  instances.Expect(a);
  EXPECT_LT(instances.GoneFor(a), std::chrono::steady_clock::duration::zero());
  instances.Left(a);
  const std::chrono::steady_clock::duration first = instances.GoneFor(a);
  EXPECT_GE(first, std::chrono::steady_clock::duration::zero());
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  instances.Left(a);  // a second notice of the same leave does not restart the count
  EXPECT_GE(instances.GoneFor(a) - first, std::chrono::milliseconds(5));
  instances.Seen(a);
  EXPECT_FALSE(instances.Gone(a));
  EXPECT_FALSE(instances.Done(a)) << "back: not to be unregistered";
  instances.Seen(Id16{9});  // unknown: harmless
  EXPECT_EQ(instances.clients(), 0);
}

TEST(WorkerPoolTest, FullQueueRefusesAtOnceAndShutdownRejectsQueued) {
  WorkerPool pool(1, 2);
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::atomic<int> ran{0}, rejected{0};
  std::promise<void> started;
  ASSERT_TRUE(pool.TrySubmit({[&] {
                                started.set_value();
                                released.wait();
                                ++ran;
                              },
                              [&] { ++rejected; }}));
  started.get_future().wait();  // the worker is busy now
  EXPECT_TRUE(pool.TrySubmit({[&] { ++ran; }, [&] { ++rejected; }}));
  EXPECT_TRUE(pool.TrySubmit({[&] { ++ran; }, [&] { ++rejected; }}));
  EXPECT_FALSE(pool.TrySubmit({[&] { ++ran; }, [&] { ++rejected; }}));
  EXPECT_EQ(pool.queue_depth(), 2);
  EXPECT_EQ(pool.in_flight(), 1);
  std::thread stopper([&] { pool.Shutdown(); });
  // Shutdown rejects the two queued jobs, then waits for the running one.
  while (rejected.load() < 2) std::this_thread::yield();
  release.set_value();
  stopper.join();
  EXPECT_EQ(ran.load(), 1);
  EXPECT_EQ(rejected.load(), 2);
  EXPECT_FALSE(pool.TrySubmit({[&] { ++ran; }, nullptr}));
}

// Holds a one-worker pool's worker until Release(): jobs submitted meanwhile queue.
class HeldWorker {
 public:
  explicit HeldWorker(WorkerPool* pool) {
    std::promise<void> started;
    const bool submitted = pool->TrySubmit({[this, &started] {
                                              started.set_value();
                                              released_.wait();
                                            },
                                            nullptr});
    EXPECT_TRUE(submitted);
    if (submitted) started.get_future().wait();
  }
  // Released at the latest here (declared after the pool, so before its shutdown).
  ~HeldWorker() { Release(); }
  void Release() {
    if (!released_once_) release_.set_value();
    released_once_ = true;
  }

 private:
  bool released_once_{false};
  std::promise<void> release_;
  std::shared_future<void> released_{release_.get_future().share()};
};

TEST(WorkerPoolTest, LanesAreServedInTurnAndFillApart) {
  WorkerPool pool(1, 3);
  HeldWorker held(&pool);  // everything below queues
  std::mutex mutex;
  std::string order;  // 'p' for a plan-lane job, 'o' for an object-lane job, as run
  const auto job = [&](char tag) {
    return WorkerPool::Job{[&mutex, &order, tag] {
                             std::lock_guard<std::mutex> lock(mutex);
                             order += tag;
                           },
                           nullptr};
  };
  for (int i = 0; i < 3; ++i) {
    EXPECT_FALSE(pool.LaneFull(0)) << i << " queued";
    ASSERT_TRUE(pool.TrySubmit(job('p'), 0));
  }
  EXPECT_TRUE(pool.LaneFull(0));
  EXPECT_FALSE(pool.TrySubmit(job('p'), 0)) << "the plan lane is full";
  EXPECT_FALSE(pool.LaneFull(1)) << "lanes fill apart";
  EXPECT_TRUE(pool.TrySubmit(job('o'), 1)) << "a full plan lane must not refuse an object request";
  EXPECT_TRUE(pool.TrySubmit(job('o'), 1));
  EXPECT_EQ(pool.queue_depth(), 5);
  EXPECT_EQ(pool.lane_depths()[0], 3);
  EXPECT_EQ(pool.lane_depths()[1], 2);
  EXPECT_THROW(pool.TrySubmit(job('x'), 2), std::invalid_argument);
  EXPECT_THROW(pool.LaneFull(-1), std::invalid_argument);
  held.Release();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (;;) {  // Shutdown() would reject what is still queued: wait for all five first
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (order.size() == 5 || std::chrono::steady_clock::now() > deadline) break;
    }
    std::this_thread::yield();
  }
  pool.Shutdown();
  // The blocking job was a plan, so the object lane goes first, then they alternate
  // until only plans are left: objects are not held back behind every queued plan.
  EXPECT_EQ(order, "opopp");
}

// A job still queued at its deadline is expired then (on the pool's timer),
// not when a worker frees up; others queued with it are untouched.
TEST(WorkerPoolTest, QueuedJobsExpireAtTheirDeadline) {
  using Clock = std::chrono::steady_clock;
  WorkerPool pool(1, 4);
  HeldWorker held(&pool);  // everything below queues
  std::atomic<int> ran{0}, expired_late{0};
  std::promise<void> expired;
  WorkerPool::Job soon{[&] { ++ran; }, nullptr, [&] { expired.set_value(); }, Clock::now() + std::chrono::milliseconds(50)};
  WorkerPool::Job untimed{[&] { ++ran; }, nullptr};
  WorkerPool::Job later{[&] { ++ran; }, nullptr, [&] { ++expired_late; }, Clock::now() + std::chrono::minutes(10)};
  ASSERT_TRUE(pool.TrySubmit(std::move(later)));
  ASSERT_TRUE(pool.TrySubmit(std::move(soon)));
  ASSERT_TRUE(pool.TrySubmit(std::move(untimed)));
  // The worker stays busy until the first deadline's job has been expired.
  ASSERT_EQ(expired.get_future().wait_for(std::chrono::seconds(30)), std::future_status::ready);
  EXPECT_EQ(pool.queue_depth(), 2);
  held.Release();
  while (ran.load() < 2) std::this_thread::yield();
  pool.Shutdown();
  EXPECT_EQ(ran.load(), 2);
  EXPECT_EQ(expired_late.load(), 0);
}

// A job that lets an exception out (its own reply failed) costs neither the
// worker nor the process: the next job still runs, and a rejected or expired
// one that throws does not stop the others.
TEST(WorkerPoolTest, AJobThatThrowsLeavesThePoolServing) {
  using Clock = std::chrono::steady_clock;
  WorkerPool pool(1, 4);
  std::promise<void> second;
  ASSERT_TRUE(pool.TrySubmit({[] { throw std::runtime_error("reply failed"); }, nullptr}));
  ASSERT_TRUE(pool.TrySubmit({[&] { second.set_value(); }, nullptr}));
  ASSERT_EQ(second.get_future().wait_for(std::chrono::seconds(30)), std::future_status::ready);
  HeldWorker held(&pool);
  std::atomic<int> rejected{0};
  std::promise<void> expired;
  ASSERT_TRUE(pool.TrySubmit({nullptr, nullptr, [] { throw std::runtime_error("expire failed"); },
                              Clock::now() + std::chrono::milliseconds(10)}));
  ASSERT_TRUE(pool.TrySubmit({nullptr, nullptr, [&] { expired.set_value(); }, Clock::now() + std::chrono::milliseconds(20)}));
  ASSERT_EQ(expired.get_future().wait_for(std::chrono::seconds(30)), std::future_status::ready);
  ASSERT_TRUE(pool.TrySubmit({[] {}, [] { throw std::runtime_error("reject failed"); }}));
  ASSERT_TRUE(pool.TrySubmit({[] {}, [&] { ++rejected; }}));
  // Shutdown rejects both queued jobs, then waits for the held worker: released
  // once the second rejection has run (or after a while, to fail rather than hang).
  std::thread releaser([&] {
    const Clock::time_point give_up = Clock::now() + std::chrono::seconds(30);
    while (rejected.load() == 0 && Clock::now() < give_up) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    held.Release();
  });
  pool.Shutdown();
  releaser.join();
  EXPECT_EQ(rejected.load(), 1);
}

TEST(WorkerPoolTest, RefusesBadSizes) {
  EXPECT_NE(ErrorOf([] { WorkerPool(0, 1); }).find("worker threads 0"), std::string::npos);
  EXPECT_NE(ErrorOf([] { WorkerPool(1, 0); }).find("queue capacity 0"), std::string::npos);
  EXPECT_NE(ErrorOf([] { WorkerPool(2, 1, {0, -1}); }).find("lane 1 limit -1"), std::string::npos);
}

// A lane limited to one worker of two runs one job at a time and leaves the
// other worker to the other lane, however many of its jobs wait.
TEST(WorkerPoolTest, LimitedLaneLeavesAWorkerToTheOther) {
  WorkerPool pool(2, 4, {0, 1});
  EXPECT_EQ(pool.lane_workers(0), 2);
  EXPECT_EQ(pool.lane_workers(1), 1);
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::atomic<int> objects_started{0};
  const auto slow_object = [&] {
    return WorkerPool::Job{[&] {
                             ++objects_started;
                             released.wait();
                           },
                           nullptr};
  };
  ASSERT_TRUE(pool.TrySubmit(slow_object(), 1));
  ASSERT_TRUE(pool.TrySubmit(slow_object(), 1));
  while (objects_started.load() < 1) std::this_thread::yield();
  // The second object job waits although a worker is free: a plan gets it.
  std::promise<void> planned;
  ASSERT_TRUE(pool.TrySubmit({[&] { planned.set_value(); }, nullptr}, 0));
  planned.get_future().wait();
  EXPECT_EQ(objects_started.load(), 1);
  EXPECT_EQ(pool.queue_depth(), 1);
  release.set_value();  // the first ends, so the second runs
  while (objects_started.load() < 2) std::this_thread::yield();
  pool.Shutdown();
  EXPECT_EQ(objects_started.load(), 2);
}

TEST(GraspdConfigTest, CommandLine) {
  const GraspdConfig config = ParseGraspdArgs(
      {"--domain", "12", "--threads", "3", "--object", "ball=sphere:radius=0.05", "--object", "b=box:x=1,y=1,z=1"});
  EXPECT_EQ(config.service.domain_id, 12);
  EXPECT_EQ(config.service.threads, 3);
  ASSERT_EQ(config.objects.size(), 2u);
  EXPECT_EQ(config.objects[0].name, "ball");
  EXPECT_EQ(config.objects[0].spec, "sphere:radius=0.05");
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--object", "ball"}); }).find("'ball' is not NAME=SPEC"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--threads", "x"}); }).find("--threads: 'x' is not an integer"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--domain", "999"}); }).find("domain 999"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--bogus"}); }).find("unknown option '--bogus'"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--domain", "3", "--domain", "4"}); }).find("--domain is given twice"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--threads", "2", "--threads", "2"}); }).find("--threads is given twice"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--models-unit", "mm", "--models-unit", "m"}); })
                .find("--models-unit is given twice"),
            std::string::npos);
  // Repeatable: objects and folders.
  EXPECT_EQ(ParseGraspdArgs({"--object", "a=sphere:radius=0.1", "--object", "b=sphere:radius=0.2"}).objects.size(), 2u);
  EXPECT_EQ(ParseGraspdArgs({"--models", "m"}).models_unit, LengthUnit::kMetre);
  EXPECT_EQ(ParseGraspdArgs({"--models", "m", "--models-unit", "mm"}).models_unit, LengthUnit::kMillimetre);
  EXPECT_NE(ErrorOf([] { ParseGraspdArgs({"--models-unit", "inch"}); }).find("--models-unit: "), std::string::npos);
}

TEST(GraspdConfigTest, JsonFileResolvesRelativePathsAndLimits) {
  GraspdConfig config;
  ApplyConfigJson(R"({"model_root": "models", "objects": [{"name": "mug", "spec": "mug.stl:scale=mm"},
                      {"name": "ball", "spec": "sphere:radius=0.04"}],
                      "limits": {"max_sets": 500, "max_top_k": 8}, "threads": 2})",
                  "/etc/graspd", config);
  EXPECT_EQ(config.service.model_root, fs::path("/etc/graspd/models"));
  ASSERT_EQ(config.objects.size(), 2u);
  EXPECT_EQ(config.objects[0].spec, "/etc/graspd/models/mug.stl:scale=mm");
  EXPECT_EQ(config.objects[1].spec, "sphere:radius=0.04");
  EXPECT_EQ(config.service.limits.max_sets, 500);
  EXPECT_EQ(config.service.limits.max_top_k, 8);
  EXPECT_EQ(config.service.threads, 2);
}

// A mistyped primitive is named as such, from the command line and from a file.
TEST(GraspdConfigTest, UnknownPrimitiveIsNamed) {
  GraspdConfig config;
  ApplyConfigJson(R"({"model_root": "models", "objects": [{"name": "b", "spec": "torus:r=1"},
                      {"name": "m", "spec": "mug.stl:scale=mm"}]})",
                  "/etc/graspd", config);
  ASSERT_EQ(config.objects.size(), 2u);
  EXPECT_EQ(config.objects[0].spec, "torus:r=1");
  EXPECT_EQ(config.objects[1].spec, "/etc/graspd/models/mug.stl:scale=mm");
  const std::string error = ErrorOf([] { ObjectModel::FromSpec("torus:r=1"); });
  EXPECT_NE(error.find("unknown primitive 'torus' (sphere, cylinder, box)"), std::string::npos) << error;
}

TEST(GraspdConfigTest, JsonErrorsNameTheKey) {
  GraspdConfig config;
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson(R"({"limit": {}})", "/", config); }).find("unknown key 'limit'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson(R"({"limits": {"max_sets": "many"}})", "/", config); })
                .find("config.limits.max_sets"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson("{", "/", config); }).find("config is not valid JSON"), std::string::npos);
  // Two values of one key: refused, not one of them silently kept.
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson(R"({"threads": 300, "threads": 1})", "/", config); })
                .find("config has the key 'threads' twice in one object"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson(R"({"limits": {"max_sets": 1e400}})", "/", config); })
                .find("config is not valid JSON"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson(R"({"objects": [{"name": "", "spec": "x"}]})", "/", config); })
                .find("config.objects[0].name is empty"),
            std::string::npos);
  // The value as written and what it should be, not the JSON library's words
  // (nor 1e30 turned into -9223372036854775808).
  const struct {
    const char* json;
    const char* message;
  } cases[] = {
      {R"({"limits": {"max_sets": 1e30}})",
       "config.limits.max_sets: 1e+30 is not an integer in -9223372036854775808..9223372036854775807"},
      {R"({"limits": {"max_sets": 2.5}})", "config.limits.max_sets: 2.5 is not an integer"},
      {R"({"threads": "four"})", "config.threads: \"four\" is not an integer in -2147483648..2147483647"},
      {R"({"threads": 3000000000})", "config.threads: 3000000000 is not an integer in"},
      {R"({"load_model_root": 1})", "config.load_model_root: 1 is not true or false"},
      {R"({"limits": {"max_time_budget_ms": "soon"}})", "config.limits.max_time_budget_ms: \"soon\" is not a number"},
      {R"({"objects": [{"name": "a"}]})", "config.objects[0].spec: missing"},
      {R"({"threads": 2147483648.0})", "config.threads: 2147483648.0 is not an integer in -2147483648..2147483647"},
      {R"({"limits": {"max_sets": 1e19}})", "config.limits.max_sets: 1e+19 is not an integer"},
      {R"({"threads": [1, 2]})", "config.threads: an array of 2 is not an integer"},
      // Long values are cut: the message names the key and the start of the value.
      {R"({"threads": "four four four four four four four four four four four four four four"})",
       "config.threads: \"four four four four four four four four four four four four fou... is not"},
  };
  for (const auto& c : cases) {
    GraspdConfig fresh;
    const std::string error = ErrorOf([&] { ApplyConfigJson(c.json, "/", fresh); });
    EXPECT_NE(error.find(c.message), std::string::npos) << c.json << ": " << error;
  }
  // A deeply nested value is reported by its kind, not printed (which recursed
  // until the stack ran out).
  GraspdConfig deep;
  const std::string nested = std::string(100000, '[') + std::string(100000, ']');
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson("{\"threads\": " + nested + "}", "/", deep); })
                .find("config.threads: an array of 1 is not an integer"),
            std::string::npos);
  GraspdConfig integral;
  ApplyConfigJson(R"({"limits": {"max_sets": 1e6}})", "/", integral);  // an integer written as a double
  EXPECT_EQ(integral.service.limits.max_sets, 1000000);
  // The mesh sandbox's limits, raised for large trusted meshes, and checked.
  GraspdConfig roomy;
  ApplyConfigJson(R"({"mesh_sandbox": {"address_space_bytes": 17179869184, "cpu_seconds": 120,
                                       "wall_seconds": 180, "max_output_bytes": 1073741824}})",
                  "/", roomy);
  EXPECT_EQ(roomy.service.mesh_sandbox.address_space_bytes, std::int64_t{16} << 30);
  EXPECT_EQ(roomy.service.mesh_sandbox.cpu_seconds, 120);
  EXPECT_EQ(roomy.service.mesh_sandbox.wall_seconds, 180.0);
  EXPECT_EQ(roomy.service.mesh_sandbox.max_output_bytes, std::int64_t{1} << 30);
  EXPECT_NO_THROW(ValidateServiceOptions(roomy.service));
  GraspdConfig typo;
  EXPECT_NE(ErrorOf([&] { ApplyConfigJson(R"({"mesh_sandbox": {"cpu": 5}})", "/", typo); })
                .find("config.mesh_sandbox: unknown key 'cpu'"),
            std::string::npos);
  GraspdConfig zero;
  ApplyConfigJson(R"({"mesh_sandbox": {"cpu_seconds": 0}})", "/", zero);
  EXPECT_NE(ErrorOf([&] { ValidateServiceOptions(zero.service); }).find("cpu_seconds 0 must be in 1..86400"),
            std::string::npos);
  ServiceOptions few;
  few.default_sample_count = 3;
  EXPECT_NE(ErrorOf([&] { ValidateServiceOptions(few); }).find("sample_count 3 must be in 16..200000 (max_sample_count)"),
            std::string::npos)
      << ErrorOf([&] { ValidateServiceOptions(few); });
}

// A name given twice is refused, and the message says where each one is.
TEST(GraspdConfigTest, ObjectNamedTwiceSaysWhereEachIs) {
  const fs::path dir = fs::temp_directory_path() / ("graspd_dup_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / "dup.json";
  std::ofstream(file) << R"({"objects": [{"name": "a", "spec": "sphere:radius=0.1"},
                                         {"name": "a", "spec": "sphere:radius=0.2"}]})";
  const std::string in_file = ErrorOf([&] { ParseGraspdArgs({"--config", file.string()}); });
  EXPECT_NE(in_file.find("object 'a' is named twice in the configuration file (config.objects[0] and "
                         "config.objects[1])"),
            std::string::npos)
      << in_file;
  const std::string on_line = ErrorOf(
      [] { ParseGraspdArgs({"--object", "a=sphere:radius=0.1", "--object", "a=sphere:radius=0.2"}); });
  EXPECT_NE(on_line.find("object 'a' is named twice on the command line (--object a=sphere:radius=0.1 and "
                         "--object a=sphere:radius=0.2)"),
            std::string::npos)
      << on_line;
  std::ofstream(file, std::ios::trunc) << R"({"objects": [{"name": "a", "spec": "sphere:radius=0.1"}]})";
  const std::string in_both =
      ErrorOf([&] { ParseGraspdArgs({"--object", "a=box:x=1,y=1,z=1", "--config", file.string()}); });
  EXPECT_NE(in_both.find("object 'a' is named both in the configuration file (config.objects[0]) and on the "
                         "command line (--object a=box:x=1,y=1,z=1)"),
            std::string::npos)
      << in_both;
  // Distinct names pass; a programmatic config is checked the same way.
  EXPECT_NO_THROW(ParseGraspdArgs({"--config", file.string(), "--object", "b=sphere:radius=0.1"}));
  GraspdConfig config;
  config.objects = {{"c", "sphere:radius=0.1", ObjectOrigin::kCommandLine, ""},
                    {"c", "sphere:radius=0.2", ObjectOrigin::kCommandLine, ""}};
  EXPECT_NE(ErrorOf([&] { CheckObjectNames(config); })
                .find("named twice on the command line ('sphere:radius=0.1' and 'sphere:radius=0.2')"),
            std::string::npos);
  fs::remove_all(dir);
}

// Names are published, logged and printed: nothing that forges a log line,
// drives a terminal or is not text. Messages show the name escaped.
TEST(ObjectNameTest, ReadableNamesOnly) {
  // (A combining mark after a letter is text: "e" + U+0301.)
  const std::string good_names[] = {"mug", "Tasse \xc3\x9c-2", "a b", "\xe6\x9d\xaf", std::string(128, 'x'),
                                    "cafe\xcc\x81", "\xef\xbf\xbd",
                                    // Persian with a zero-width non-joiner; emoji with a selector
                                    // and a joiner sequence.
                                    "\xd9\x85\xdb\x8c\xe2\x80\x8c\xd8\xb1\xd9\x88\xd9\x85", "\xe2\x98\x9d\xef\xb8\x8f",
                                    "\xf0\x9f\x91\xa9\xe2\x80\x8d\xf0\x9f\x92\xbb"};
  for (const std::string& good : good_names) {
    EXPECT_NO_THROW(CheckObjectName(good)) << good;
  }
  const struct {
    std::string name, message;
  } bad[] = {
      {"", "name \"\": a name must not be empty"},
      {std::string(129, 'x'), "129 bytes long, more than the limit of 128"},
      {"line1\nline2", "name \"line1\\x0aline2\": control character U+000A at byte 5"},
      {"x\x1b[2J", "control character U+001B at byte 1"},
      {std::string("a\0b", 3), "control character U+0000 at byte 1"},
      {"\xc2\x85", "control character U+0085 at byte 0"},  // NEL, a C1 control
      {"caf\xe9", "not valid UTF-8 at byte 3"},             // Latin-1
      {"\xc0\xaf", "not valid UTF-8 at byte 0"},           // overlong '/'
      {"\xed\xa0\x80", "not valid UTF-8 at byte 0"},      // a surrogate
      {" mug", "begins or ends with a space"},
      {"   ", "begins or ends with a space"},
      {"mug\xc2\xa0", "begins or ends with a space"},                    // NBSP
      {"gum\xe2\x80\xae" "exe.stl", "invisible format character U+202E at byte 3"},  // RTL override
      {"mug\xe2\x80\x8b", "invisible format character U+200B at byte 3"},      // zero-width space
      {"a\xe2\x80\xa8" "b", "invisible format character U+2028 at byte 1"},      // line separator
      {"\xef\xbb\xbfmug", "invisible format character U+FEFF at byte 0"},      // BOM
      {"mug\xf3\xa0\x80\x81", "invisible format character U+E0001 at byte 3"},  // language tag
      {"mug\xef\xbf\xbf", "noncharacter U+FFFF at byte 3"},
      {"a\xef\xb7\x90", "noncharacter U+FDD0 at byte 1"},
      {"\xf4\x8f\xbf\xbe", "noncharacter U+10FFFE at byte 0"},
      {"\xcc\x81mug", "begins with the combining mark U+0301"},  // an acute accent on nothing
      {"\xef\xb8\x8fmug", "invisible format character U+FE0F at byte 0"},       // selector on nothing
      {"mug\xe2\x80\x8d", "invisible format character U+200D at byte 3"},       // joiner to nothing
      {"a \xe2\x80\x8c" "b", "invisible format character U+200C at byte 2"},    // after a space
      {"m\xe3\x85\xa4g", "invisible format character U+3164 at byte 1"},        // Hangul filler
      {"a\xcd\x8f" "b", "invisible format character U+034F at byte 1"},          // grapheme joiner
  };
  for (const auto& b : bad) {
    const std::string error = ErrorOf([&] { CheckObjectName(b.name); });
    EXPECT_NE(error.find(b.message), std::string::npos) << EscapeName(b.name) << ": " << error;
  }
  EXPECT_NE(ErrorOf([] { CheckObjectName("", "object_name"); }).find("object_name \"\""), std::string::npos);
  EXPECT_EQ(EscapeName(std::string(70, 'a')), std::string(64, 'a') + "...");
  // At start-up too, naming the entry.
  const std::string on_line = ErrorOf([] { ParseGraspdArgs({"--object", "bad\tname=sphere:radius=0.1"}); });
  EXPECT_NE(on_line.find("name \"bad\\x09name\": control character U+0009"), std::string::npos) << on_line;
}

// deploy/graspd.example.json, as shipped, is what the README points new users
// to: it must parse, name an existing model root (graspd refuses one that is not
// a directory) and load every object it lists.
TEST(GraspdConfigTest, ShippedExampleLoadsAsShipped) {
  constexpr int kSamples = 500;  // enough to build each model; the file's 20000 are slow here
  constexpr double kBoxTol = 1e-12;
  const Eigen::Vector3d kBlockSize(0.06, 0.04, 0.03);  // deploy/models/block.obj, 60 x 40 x 30 mm
  const char* source_dir = std::getenv("GRASPD_SOURCE_DIR");
  const fs::path source =
      source_dir != nullptr ? fs::path(source_dir) : fs::path(__FILE__).parent_path().parent_path().parent_path();
  const fs::path example = source / "deploy" / "graspd.example.json";
  ASSERT_TRUE(fs::is_regular_file(example)) << example;
  const GraspdConfig config = ParseGraspdArgs({"--config", example.string()});
  EXPECT_TRUE(fs::is_directory(config.service.model_root)) << config.service.model_root;
  SamplingOptions sampling;
  sampling.count = kSamples;
  ASSERT_EQ(config.model_folders.size(), 1u);
  const ModelFolder folder = ListModelFolder(config.model_folders[0]);
  for (const std::string& line : folder.skipped) ADD_FAILURE() << line;
  ASSERT_EQ(folder.stems.size(), 1u);
  ASSERT_EQ(folder.stems[0].files.size(), 1u);
  EXPECT_EQ(folder.stems[0].files[0].filename(), "block.obj");
  const auto block = ObjectModel::LoadMesh(folder.stems[0].files[0].string(), config.models_unit, sampling, "block");
  const ObjectReport& report = block->report();
  EXPECT_TRUE(report.watertight);
  for (const std::string& warning : report.warnings) ADD_FAILURE() << "block.obj: " << warning;
  EXPECT_LT(((report.bbox_max_O - report.bbox_min_O) - kBlockSize).norm(), kBoxTol);
  ASSERT_FALSE(config.objects.empty());
  for (const StartupObject& object : config.objects) {
    EXPECT_NO_THROW(ObjectModel::FromSpec(object.spec, sampling, object.name)) << object.where;
  }
}

TEST(GraspdConfigTest, LimitsAreValidated) {
  ServiceOptions options;
  options.limits.max_top_k = 65;
  EXPECT_NE(ErrorOf([&] { ValidateServiceOptions(options); }).find("limits.max_top_k 65"), std::string::npos);
  options = ServiceOptions{};
  options.limits.default_deadline_ms = options.limits.max_deadline_ms * 2;
  EXPECT_NE(ErrorOf([&] { ValidateServiceOptions(options); }).find("limits.default_deadline_ms"), std::string::npos);
  // More objects than a client reads of the catalogue at once.
  options = ServiceOptions{};
  options.limits.max_objects = kMaxCatalogueObjects + 1;
  EXPECT_NE(ErrorOf([&] { ValidateServiceOptions(options); }).find("limits.max_objects 1025 must be in 1..1024"),
            std::string::npos);
  options.limits.max_objects = kMaxCatalogueObjects;
  EXPECT_NO_THROW(ValidateServiceOptions(options));
  options = ServiceOptions{};
  options.domain_id = kMaxDomainId + 1;
  EXPECT_NE(ErrorOf([&] { ValidateServiceOptions(options); }).find("domain 233 must be in 0..232"), std::string::npos);
}

// Without CYCLONEDDS_URI the project's loopback configuration is found from the
// executable's place (<build>/tests/../../deploy); a user's choice is kept. Each
// runs in a fresh child process, since the first call decides for the process.
TEST(DdsConfigTest, UnsetUriFindsTheProjectsLoopbackConfig) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        unsetenv("CYCLONEDDS_URI");
        const std::string uri = dds::EnsureDdsConfig();
        const char* env = std::getenv("CYCLONEDDS_URI");
        std::fprintf(stderr, "%s\n", uri.c_str());
        std::exit(env != nullptr && uri == env && uri.rfind("file:///", 0) == 0 ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "/deploy/cyclonedds-loopback\\.xml");
}

TEST(DdsConfigTest, UserUriIsKept) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        setenv("CYCLONEDDS_URI", "file:///etc/site/cyclonedds.xml", 1);
        std::exit(dds::EnsureDdsConfig() == "file:///etc/site/cyclonedds.xml" ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

}  // namespace
}  // namespace grasp::service
