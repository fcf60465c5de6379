// Fixed-lag synthesis: audio vectors in one frame at a time, each visual
// frame out as soon as `lag` frames after it have arrived (or at the end).
//   states   Viterbi one frame at a time, traced back `lag` frames from the
//            best state now (fixed-lag Viterbi);
//   LMS-HMM  the conditional mean E[v | a, q] in the decided state;
//   R-HMM    eq. 3's smooth trajectory over the decided frame and its lag
//            window, with the frame before it fixed at its decided value (a
//            sliding-window smoother);
//   HMMI     its EM over the same window, started from the previous window's
//            estimates (LMS-HMM's for the new frame), the first frame's state
//            distributed as the forward message of the decided frames says;
//   lms-mlpg, hmmi-mlpg  as R-HMM and HMMI, with the trajectory solve of
//            SPEC §1.5 over the window after the last decided frame.
// Until lag + 1 frames have arrived nothing is decided: finish() then decides
// them with CrossModalHmm::synthesize on the frames as one batch, so a lag at
// least as long as the utterance gives offline synthesis bit for bit. The
// frames are pushed one at a time whatever the chunks the audio came in, so
// the output does not depend on them.
#pragma once

#include "avmap/hmm/cross_modal.hpp"

#include <memory>
#include <span>

namespace avmap::hmm {

class StreamingSynthesizer {
 public:
  // `mapper` must outlive this. lag ≥ 0 frames.
  StreamingSynthesizer(const CrossModalHmm& mapper, int lag);
  ~StreamingSynthesizer();
  StreamingSynthesizer(StreamingSynthesizer&&) noexcept;

  // One frame's audio vector (the mapper's audio_dim values, finite).
  void push(std::span<const double> audio);
  // The end of the utterance: every frame not yet decided is.
  void finish();
  // The visual frames decided since the last call, in order (rows of
  // visual_dim values).
  RowMatrix take();

  int lag() const noexcept;
  Eigen::Index frames_in() const noexcept;
  Eigen::Index frames_out() const noexcept;
  // HMMI and hmmi-mlpg: EM iterations over all windows so far, and windows.
  long hmmi_iterations() const noexcept;
  long hmmi_windows() const noexcept;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace avmap::hmm
