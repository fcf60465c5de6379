// The synthesis cache and the decoding step (synthesis.hpp).
#include "synthesis.hpp"

#include "avmap/kernels/error.hpp"

namespace avmap::hmm {
namespace detail {

void check_audio(const CrossModalHmm& m, ConstRowMatrixRef audio, std::string_view who) {
  if (audio.rows() < 1) fail("{}: the audio sequence is empty", who);
  if (audio.cols() != m.audio_dim) fail("{}: audio has {} dimensions, the model expects {}", who, audio.cols(), m.audio_dim);
  if (!audio.allFinite()) fail("{}: the audio has a non-finite value", who);
}

Decoded decode_one(const Emissions& emissions, const Chain& chain, int mixtures, ConstRowMatrixRef frames, EmissionScratch& w) {
  Decoded d;
  d.log_joint.resize(frames.rows(), emissions.components());
  emissions.log_joint(frames, d.log_joint, w);
  d.path = viterbi(chain, mixtures, d.log_joint);
  return d;
}

std::vector<int> path_components(const ViterbiPath& path, int mixtures) {
  std::vector<int> k(path.states.size());
  for (std::size_t t = 0; t < k.size(); ++t) k[t] = path.states[t] * mixtures + path.components[t];
  return k;
}

}  // namespace detail

SynthesisCache::SynthesisCache(const CrossModalHmm& m) {
  if (m.audio.dim == m.audio_dim && m.audio.states > 0) {
    audio.emplace(m.audio, DensityForm::automatic, "synthesize: audio model");
    audio_chain = make_chain(m.audio);
    audio_mixtures = m.audio.mixtures;
  }
  if (m.joint.states > 0 && m.audio_dim > 0 && m.visual_dim > 0) {
    if (m.joint.dim == m.audio_dim + m.visual_dim) {
      lms.emplace(m.joint, m.audio_dim);
      joint.emplace(m.joint, m.audio_dim);
    } else if (m.joint.dim == m.audio_dim + 2 * m.visual_dim) {
      joint.emplace(m.joint, m.audio_dim);
      joint_on_deltas = true;
    }
  }
}

bool SynthesisCache::serves(MappingMethod method) const {
  if (!audio) return false;
  if (method == MappingMethod::rhmm) return true;
  if (is_trajectory(method)) return joint && joint_on_deltas;
  return lms && joint && !joint_on_deltas;
}

}  // namespace avmap::hmm
