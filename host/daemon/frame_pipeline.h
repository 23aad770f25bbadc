// Processing as frames arrive (docs/daemon.md "Processing as frames arrive"): each lamp frame
// the capture accepts is handed to a worker thread, which does that lamp's share of the
// stack's preparation while the next lamp settles — the bundle's white board for the lamp
// converted to the stack's codes (calib::StackWhiteFrame, the conversion ApplyBundle does for
// every lamp after the last frame otherwise) and the frame's size checked against it — so
// that when the last frame lands only ApplyBundle's metadata is left before the estimator.
//
// The estimator reads the uint16 frames and boards in place and does dark subtraction,
// flat-field and the saturation test inside its per-pixel kernel (fast_pass.h), in one fixed
// order of float operations shared with its scalar path: a float frame prepared here would
// double a frame's memory and have no reader.  Finish's stack is the one ApplyBundle would
// give for the same frames, byte for byte (frame_pipeline_test.cpp).
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "calib/bundle.h"
#include "common/result.h"
#include "daemon/job_runner.h"
#include "imaging/image.h"
#include "imaging/stack.h"

namespace impasto::daemon {

class FramePipeline {
 public:
  using Clock = std::chrono::steady_clock;

  // `bundle` is borrowed for the pipeline's life; `lamp_index[i]` is the bundle lamp of the
  // job's frame i; `source` names the stack in errors ("impastod job NAME").
  FramePipeline(const calib::Bundle& bundle, std::vector<int> lamp_index, std::string source);
  ~FramePipeline();  // stops and joins the worker
  FramePipeline(const FramePipeline&) = delete;
  FramePipeline& operator=(const FramePipeline&) = delete;

  // Frame `index` of the job, just accepted or read back from disk on resume: its image moves
  // into the pipeline (the entry keeps its lamp and rig lamp).  Frames may come in any order;
  // a frame given again at an index replaces the earlier one (a retaken frame).  Refused,
  // naming the frame: an index outside the job, a lamp that is not the job's lamp at that
  // index, or a call after Finish.
  Status Take(int index, CapturedFrame& frame);

  // Waits for the worker and returns the stack the estimator reads: the frames in the job's
  // order with the bundle applied and `dark` (the capture's own) as its dark frame.  The first
  // error of the worker, or the frames never given, fail it.  Once only.
  Result<imaging::Stack> Finish(std::optional<imaging::ImageU16> dark);

  // When the last frame was given (Take); the pipeline's creation when none was.
  Clock::time_point last_frame_at() const;
  // Time the worker spent preparing frames, and how long Finish waited for it.
  double prepare_ms() const;
  int frames_prepared() const;  // hand-overs the worker has finished (a retake counts again)
  double finish_wait_ms() const { return finish_wait_ms_; }

 private:
  struct Slot {
    std::optional<CapturedFrame> frame;
    std::optional<imaging::ImageU16> white;  // StackWhiteFrame of the slot's lamp
    std::optional<Error> error;              // the worker's, for this frame
  };
  void Work();
  void Prepare(size_t index);
  std::string FrameName(size_t index) const;

  const calib::Bundle& bundle_;
  const std::vector<int> lamp_index_;
  const std::string source_;
  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::deque<size_t> todo_;   // slots to prepare, in arrival order
  std::vector<Slot> slots_;
  bool finishing_ = false;
  Clock::time_point last_frame_at_;
  double prepare_ms_ = 0.0;
  int prepared_ = 0;
  double finish_wait_ms_ = 0.0;
  std::thread worker_;  // last: started once everything above exists
};

}  // namespace impasto::daemon
