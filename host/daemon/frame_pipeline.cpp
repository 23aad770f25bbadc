// FramePipeline: the per-lamp preparation on a worker thread (frame_pipeline.h).
#include "daemon/frame_pipeline.h"

#include "common/elapsed.h"

namespace impasto::daemon {

FramePipeline::FramePipeline(const calib::Bundle& bundle, std::vector<int> lamp_index, std::string source)
    : bundle_(bundle), lamp_index_(std::move(lamp_index)), source_(std::move(source)),
      slots_(lamp_index_.size()), last_frame_at_(Clock::now()), worker_([this] { Work(); }) {}

FramePipeline::~FramePipeline() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    todo_.clear();  // a job that ends without Finish (a failed capture) needs none of it
    finishing_ = true;
  }
  wake_.notify_all();
  if (worker_.joinable()) worker_.join();
}

std::string FramePipeline::FrameName(size_t index) const {
  const auto k = static_cast<size_t>(lamp_index_[index]);
  const std::string lamp = k < bundle_.lamps.size() ? bundle_.lamps[k].name : "?";
  return "frame " + std::to_string(index + 1) + " (lamp " + lamp + ")";
}

Status FramePipeline::Take(int index, CapturedFrame& frame) {
  if (index < 0 || static_cast<size_t>(index) >= lamp_index_.size()) {
    return MakeError(ErrorCode::kOutOfRange,
                     "frame index " + std::to_string(index + 1) + " outside the job's " +
                         std::to_string(lamp_index_.size()) + " lamps",
                     source_);
  }
  const auto i = static_cast<size_t>(index);
  const auto k = static_cast<size_t>(lamp_index_[i]);
  if (k >= bundle_.lamps.size() || bundle_.lamps[k].name != frame.lamp) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "lamp " + frame.lamp + " given where the job has " + FrameName(i), source_);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (finishing_) {
      return MakeError(ErrorCode::kInternal, FrameName(i) + " given after the stack was finished", source_);
    }
    Slot& s = slots_[i];
    // A retaken frame replaces the earlier one, and its check is done again.
    s.frame = CapturedFrame{frame.lamp, frame.rig_lamp, std::move(frame.image)};
    s.error.reset();
    todo_.push_back(i);
    last_frame_at_ = Clock::now();
  }
  wake_.notify_one();
  return OkStatus();
}

void FramePipeline::Work() {
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    wake_.wait(lock, [&] { return finishing_ || !todo_.empty(); });
    if (todo_.empty()) return;  // finishing, nothing left
    const size_t i = todo_.front();
    todo_.pop_front();
    lock.unlock();
    const auto t0 = Clock::now();
    Prepare(i);
    const double ms = MsSince(t0);
    lock.lock();
    prepare_ms_ += ms;
    ++prepared_;
  }
}

// One lamp's share of ApplyBundle: its board in the stack's codes (once per lamp; a retaken
// frame reuses it) and the frame's size against it.
void FramePipeline::Prepare(size_t i) {
  std::optional<imaging::ImageU16> white;
  bool need_white = false;
  int frame_w = 0, frame_h = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    need_white = !bundle_.white.empty() && !slots_[i].white;
    if (slots_[i].frame) frame_w = slots_[i].frame->image.width(), frame_h = slots_[i].frame->image.height();
  }
  std::optional<Error> error;
  if (need_white) {
    auto w = calib::StackWhiteFrame(bundle_, static_cast<size_t>(lamp_index_[i]));
    if (w.ok()) white = std::move(w).value();
    else error = w.error();
  }
  std::lock_guard<std::mutex> lock(mu_);
  Slot& s = slots_[i];
  if (white) s.white = std::move(white);
  if (!error && s.white && (s.white->width() != frame_w || s.white->height() != frame_h)) {
    error = MakeError(ErrorCode::kInvalidArgument,
                      "the frame is " + std::to_string(frame_w) + "x" + std::to_string(frame_h) +
                          ", the bundle's white frame " + std::to_string(s.white->width()) + "x" +
                          std::to_string(s.white->height()) + " (calibration " + bundle_.version_id + ")",
                      source_ + ": " + FrameName(i));
  }
  if (error) s.error = std::move(error);
}

Result<imaging::Stack> FramePipeline::Finish(std::optional<imaging::ImageU16> dark) {
  const auto t0 = Clock::now();
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (finishing_) return MakeError(ErrorCode::kInternal, "the stack was already finished", source_);
    finishing_ = true;  // the worker drains what is queued, then ends
  }
  wake_.notify_all();
  worker_.join();
  finish_wait_ms_ = MsSince(t0);
  std::string missing;
  for (size_t i = 0; i < slots_.size(); ++i) {
    if (!slots_[i].frame) missing += (missing.empty() ? "" : ", ") + FrameName(i);
  }
  if (!missing.empty()) return MakeError(ErrorCode::kNotFound, "frames never taken: " + missing, source_);
  for (const Slot& s : slots_) {
    if (s.error) return *s.error;
  }
  // BuildStack's stack (job_process.cpp before the pipeline), field for field.
  imaging::Stack stack;
  stack.source = source_;
  stack.format = "impasto-daemon";
  stack.encoding = imaging::Encoding::kLinear;
  std::vector<imaging::ImageU16> white;
  for (size_t i = 0; i < slots_.size(); ++i) {
    imaging::Frame f;
    f.file = FrameName(i);
    f.lamp.name = slots_[i].frame->lamp;
    f.image = std::move(slots_[i].frame->image);
    stack.frames.push_back(std::move(f));
    if (slots_[i].white) white.push_back(std::move(*slots_[i].white));
  }
  // The dark frame taken a moment before the lamps describes this exposure's sensor offset
  // and stray light better than the bundle's: it replaces it (METHOD.md eq. 3).
  IMPASTO_RETURN_IF_ERROR(calib::ApplyBundle(bundle_, &stack, std::move(white), std::move(dark)));
  return stack;
}

FramePipeline::Clock::time_point FramePipeline::last_frame_at() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_frame_at_;
}

int FramePipeline::frames_prepared() const {
  std::lock_guard<std::mutex> lock(mu_);
  return prepared_;
}

double FramePipeline::prepare_ms() const {
  std::lock_guard<std::mutex> lock(mu_);
  return prepare_ms_;
}

}  // namespace impasto::daemon
