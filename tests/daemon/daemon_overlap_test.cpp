// Processing as frames arrive, end to end: with two jobs queued, impastod captures the second
// while it processes the first (docs/daemon.md "Processing as frames arrive"), both archives
// come out right, and a SIGTERM during the overlap stops the capture with the lamps off while
// the captured job is still finished and filed.
#include <signal.h>

#include <cmath>
#include <cstring>

#include "archive/archive.h"
#include "daemon/journal.h"
#include "daemon_fixture.h"
#include "imaging/image_io.h"
#include "render/exports.h"

namespace impasto::daemon_test {
namespace {
namespace fs = std::filesystem;
using std::chrono::milliseconds;

// 480x360 and one estimator thread: job 1's processing (estimate and archive, ~1.3 s here) is
// then about three times job 2's way to its first frame (claim, bundle, dark frame, one 90 ms
// lamp step), so the overlap shows in the journal's order even on a loaded machine.
class OverlapTest : public BoothTest {
 protected:
  OverlapTest() { sim_size_ = "480x360"; }

  // Position of the first journal entry with `event` whose `key` is `value` (-1: none).
  int JournalIndex(const std::string& event, const std::string& key, const std::string& value) {
    auto j = daemon::ReadJournal(spool_ / "journal.jsonl");
    if (!j.ok()) return -1;
    for (size_t i = 0; i < j->entries.size(); ++i) {
      const auto& e = j->entries[i];
      if (e.value("event", "") == event && e.value(key, "") == value) return static_cast<int>(i);
    }
    return -1;
  }
};

bool SamePlane(const imaging::ImageF& a, const imaging::ImageF& b) {
  return a.SameShape(b) && std::memcmp(a.data(), b.data(), a.sample_count() * sizeof(float)) == 0;
}

TEST_F(OverlapTest, SecondJobCapturesWhileTheFirstIsProcessedAndBothArchivesAreRight) {
  DropJob("first");
  DropJob("second");
  ASSERT_TRUE(StartDaemon({{"estimator_threads", 1}}));
  bool ok1 = false, ok2 = false;
  const nlohmann::json r1 = WaitResult("first", milliseconds(90000), &ok1);
  const nlohmann::json r2 = WaitResult("second", milliseconds(90000), &ok2);
  ASSERT_TRUE(ok1) << r1.dump(2);
  ASSERT_TRUE(ok2) << r2.dump(2);

  // The overlap: job 2 had a frame on disk before job 1's archive was filed as done.
  const int saved2 = JournalIndex("frame_saved", "job", "second");
  const int done1 = JournalIndex("done", "job_file", "first.json");
  ASSERT_GE(saved2, 0);
  ASSERT_GE(done1, 0);
  EXPECT_LT(saved2, done1) << "job 2's first frame came after job 1 was done: no overlap";
  std::printf("journal: job 2's first frame_saved at #%d, job 1 done at #%d; job 1 last frame -> archive "
              "%.0f ms (estimate %.0f, write %.0f, stack %.1f), job 2 %.0f ms\n",
              saved2, done1, r1["last_frame_to_archive_ms"].get<double>(), r1["estimate_ms"].get<double>(),
              r1["write_ms"].get<double>(), r1["stack_ms"].get<double>(),
              r2["last_frame_to_archive_ms"].get<double>());
  // The journal's "done" carries the figure the result has.
  auto j = daemon::ReadJournal(spool_ / "journal.jsonl");
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(j->entries[static_cast<size_t>(done1)]["last_frame_to_archive_ms"], r1["last_frame_to_archive_ms"]);

  // Both archives are right: the camera replays the same frames for both jobs, so processing
  // job 1 beside job 2's capture must change nothing (exact compare), and the normals match
  // the simulator's truth (bound: the 160x120 booth's measured 0.64° plus margin).
  auto a1 = archive::ReadArchive(out_ / "first" / "painting.exr");
  auto a2 = archive::ReadArchive(out_ / "second" / "painting.exr");
  ASSERT_TRUE(a1.ok() && a2.ok());
  EXPECT_TRUE(SamePlane(a1->normal_x, a2->normal_x));
  EXPECT_TRUE(SamePlane(a1->normal_y, a2->normal_y));
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(SamePlane(a1->coefficients[k], a2->coefficients[k]));
  EXPECT_EQ(a1->calibration_version, version_id_);
  const double err = MeanNormalErrorDeg(*a2, stack_dir_ / "truth" / "normals.exr");
  std::printf("mean normal error %.3f deg (480x360)\n", err);
  EXPECT_LT(err, 0.8);
  EXPECT_EQ(SimLamps(), 0u);
}

TEST_F(OverlapTest, SigtermDuringOverlapStopsTheCaptureAndStillFilesTheCapturedJob) {
  DropJob("first");
  DropJob("second");
  ASSERT_TRUE(StartDaemon({{"estimator_threads", 1}}));
  // As soon as job 2 has a frame (job 1 then processing, as the test above shows).
  const auto end = std::chrono::steady_clock::now() + milliseconds(60000);
  while (JournalIndex("frame_saved", "job", "second") < 0 && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(milliseconds(5));
  }
  ASSERT_GE(JournalIndex("frame_saved", "job", "second"), 0);
  const bool overlapped = JournalIndex("done", "job_file", "first.json") < 0;
  daemon_.Signal(SIGTERM);
  // The exit waits for job 1's processing (about a second here); 30 s is systemd's stop timeout.
  EXPECT_EQ(daemon_.Wait(milliseconds(30000)), 0);
  EXPECT_EQ(SimLamps(), 0u);
  bool ok1 = false, ok2 = true;
  const nlohmann::json r1 = WaitResult("first", milliseconds(1000), &ok1);
  const nlohmann::json r2 = WaitResult("second", milliseconds(1000), &ok2);
  std::printf("SIGTERM %s job 1's processing\n", overlapped ? "during" : "after");
  EXPECT_TRUE(ok1) << r1.dump(2);
  EXPECT_TRUE(fs::exists(out_ / "first" / "painting.exr"));
  ASSERT_FALSE(r2.is_null());
  EXPECT_FALSE(ok2);
  EXPECT_EQ(r2["error"]["message"], "stopped");
  EXPECT_EQ(r2["error"]["where"], "SIGTERM");
  EXPECT_TRUE(fs::is_empty(spool_ / "running"));
}

}  // namespace
}  // namespace impasto::daemon_test
