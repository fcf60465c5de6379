// What synthesis computes once from a mapper's HMMs (cross_modal.cpp's batch
// synthesis and streaming.cpp's fixed-lag one share it): the audio model's
// densities and chain, LMS-HMM's regressions and the joint model's form for
// HMMI's EM; and the decoding step every mapper starts with. Private to hmm/.
#pragma once

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"

#include "hmmi_em.hpp"
#include "joint_precisions.hpp"
#include "lms_regression.hpp"

#include <tbb/enumerable_thread_specific.h>

#include <optional>
#include <string_view>
#include <vector>

namespace avmap::hmm {
namespace detail {

// Fails unless `audio` is a non-empty, finite sequence of the mapper's audio dimension.
void check_audio(const CrossModalHmm& m, ConstRowMatrixRef audio, std::string_view who);

// Component log-joints of `frames` and, with them, the Viterbi path.
struct Decoded {
  RowMatrix log_joint;
  ViterbiPath path;
};
Decoded decode_one(const Emissions& emissions, const Chain& chain, int mixtures, ConstRowMatrixRef frames, EmissionScratch& w);

// The component (state·M + mixture) a Viterbi path takes at each frame.
std::vector<int> path_components(const ViterbiPath& path, int mixtures);

}  // namespace detail

// What synthesis needs of a mapper's HMMs: the audio model's densities and
// chain (R-HMM's remapped model, or the joint's marginal), and for a joint
// model its precisions in HMMI's form with LMS-HMM's regressions (a joint on
// [a; v]: a prepared LMS-HMM mapper also serves as HMMI, which shares its
// model) or without them (a joint on [a; v; Δv], which lms-mlpg and
// hmmi-mlpg share).
struct SynthesisCache {
  std::optional<Emissions> audio;
  Chain audio_chain;
  int audio_mixtures = 1;
  std::optional<detail::LmsRegression> lms;
  std::optional<detail::JointPrecisions> joint;
  bool joint_on_deltas = false;  // the joint is on [a; v; Δv]
  // Scratch of the sentences synthesised with this cache, one per thread (kept between sentences: the
  // densities' buffers are not allocated and zeroed for each).
  mutable tbb::enumerable_thread_specific<EmissionScratch> scratch;

  explicit SynthesisCache(const CrossModalHmm& m);
  bool serves(MappingMethod method) const;
  // HMMI's and the MLPG mappers' EM on the joint (which serves() has checked).
  detail::HmmiEm hmmi() const { return detail::HmmiEm(*joint); }
  detail::MlpgEm mlpg() const { return detail::MlpgEm(*joint); }
};

}  // namespace avmap::hmm
