// The synthetic experiment of Fu et al. 2005 §III (SPEC §4): R-HMM, LMS-HMM
// and HMMI, and beside them lms-mlpg and hmmi-mlpg (SPEC §1.5), trained on the
// circles-to-figure-eight data (features/synthetic.hpp) at each speed ratio
// and scored on fresh test sequences. Shared by `avmap synthetic` and the tests.
#pragma once

#include "avmap/features/metrics.hpp"
#include "avmap/features/synthetic.hpp"
#include "avmap/hmm/cross_modal.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace avmap::pipeline {

struct SyntheticExperimentOptions {
  int states = 8;  // the paper's 8 states, one full-covariance Gaussian each
  int train_sequences = 20;
  int test_sequences = 5;
  int length = 200;
  double noise = 0.02;
  std::uint64_t seed = 1;  // training data and k-means; the test data use seed + 7919
  int threads = 0;
};

struct SyntheticCase {
  features::SpeedRatio ratio = features::SpeedRatio::one_to_one;
  double test_switch_probability = 0.5;
  std::string name;  // "1:1", …
};

// The paper's three ratios, plus 1:2 tested on audio without circle switches
// (where R-HMM's Viterbi cannot recover the video phase either).
std::vector<SyntheticCase> paper_synthetic_cases();

struct SyntheticMethodResult {
  hmm::MappingMethod method = hmm::MappingMethod::rhmm;
  std::vector<RowMatrix> predictions;  // per test sequence
  std::vector<hmm::SynthesisReport> reports;
  features::Evaluation evaluation;     // against the test video
  double roughness = 0.0;              // of the predictions over that of the test video
};

struct SyntheticCaseResult {
  SyntheticCase the_case;
  features::SyntheticSet train, test;
  hmm::CrossModalHmm rhmm, joint;  // joint: the LMS-HMM's model, which HMMI shares
  hmm::CrossModalHmm trajectory;   // lms-mlpg's model on [a; v; Δv], which hmmi-mlpg shares
  hmm::TrainingReport rhmm_training, joint_training, trajectory_training;
  std::vector<SyntheticMethodResult> methods;  // in the order of hmm::kMappingMethods
};

// Throws avmap::Error on non-positive sizes.
SyntheticCaseResult run_synthetic_case(const SyntheticCase& the_case, const SyntheticExperimentOptions& options = {});

}  // namespace avmap::pipeline
