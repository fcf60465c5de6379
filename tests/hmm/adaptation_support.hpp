// Helpers of the adaptation tests (test_cmllr.cpp, test_mllr.cpp): a joint mapper around a given joint
// HMM, and a model's total log-likelihood of a set.
#pragma once

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/cross_modal.hpp"

#include <numeric>
#include <vector>

namespace avmap::test {

// An LMS-HMM mapper on [a; v] with `joint` as its joint HMM and its audio marginal.
inline hmm::CrossModalHmm joint_mapper(const hmm::GmmHmm& joint, int audio_dim) {
  hmm::CrossModalHmm mapper;
  mapper.method = hmm::MappingMethod::lms;
  mapper.audio_dim = audio_dim;
  mapper.visual_dim = joint.dim - audio_dim;
  mapper.joint = joint;
  mapper.audio = hmm::marginal(joint, 0, audio_dim);
  return mapper;
}

// Σ_s log p(X_s | model), one thread.
inline double total_log_likelihood(const hmm::GmmHmm& model, const hmm::SequenceSet& data) {
  const std::vector<double> l = hmm::score(model, data, 1);
  return std::accumulate(l.begin(), l.end(), 0.0);
}

}  // namespace avmap::test
