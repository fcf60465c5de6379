// The mappers of bench_mappers and bench_stream: trained (10 Baum-Welch
// iterations) on 240 × 180 frames sampled from a random joint HMM of N
// states × M mixtures on [audio (D); visual (4)], with the paper's test-set
// size (15 sentences × 180 frames) sampled from it for synthesis. Built once
// per (D, N, M) and kept. The MLPG mappers' joint model is on [a; v; Δv] of
// the same data.
#pragma once

#include "avmap/hmm/cross_modal.hpp"

#include <vector>

namespace avmap::bench {

inline constexpr int kVisualDims = 4;

struct MapperSetup {
  hmm::CrossModalHmm rhmm, lms, hmmi, lms_mlpg, hmmi_mlpg;
  const hmm::CrossModalHmm& of(hmm::MappingMethod method) const;
  hmm::SequenceSet test_audio;
  std::vector<RowMatrix> lms_outputs;  // LMS-HMM's synthesis of test_audio (HMMI*'s start)
};

const MapperSetup& mapper_setup(int audio_dim, int states, int mixtures);

}  // namespace avmap::bench
