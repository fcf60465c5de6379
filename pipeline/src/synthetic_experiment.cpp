#include "avmap/pipeline/synthetic_experiment.hpp"

#include "avmap/kernels/error.hpp"

#include <limits>

namespace avmap::pipeline {

std::vector<SyntheticCase> paper_synthetic_cases() {
  return {{features::SpeedRatio::one_to_one, 0.5, "1:1"},
          {features::SpeedRatio::two_to_one, 0.5, "2:1"},
          {features::SpeedRatio::one_to_two, 0.5, "1:2"},
          {features::SpeedRatio::one_to_two, 0.0, "1:2 no-switch test"}};
}

SyntheticCaseResult run_synthetic_case(const SyntheticCase& the_case, const SyntheticExperimentOptions& o) {
  if (o.states < 1) fail("synthetic: the number of states must be at least 1, got {}", o.states);
  SyntheticCaseResult r;
  r.the_case = the_case;
  // Data: training and test sequences from different seeds.
  features::SyntheticOptions g;
  g.ratio = the_case.ratio;
  g.sequences = o.train_sequences;
  g.length = o.length;
  g.noise = o.noise;
  g.seed = o.seed;
  r.train = features::make_synthetic(g);
  g.sequences = o.test_sequences;
  g.seed = o.seed + 7919;
  g.switch_probability = the_case.test_switch_probability;
  r.test = features::make_synthetic(g);
  const auto audio = hmm::SequenceSet::concatenate(r.train.audio, "synthetic");
  const auto visual = hmm::SequenceSet::concatenate(r.train.visual, "synthetic");
  const auto test_audio = hmm::SequenceSet::concatenate(r.test.audio, "synthetic");

  // Models: R-HMM, the joint HMM that LMS-HMM and HMMI share, and the one on [a; v; Δv] of the MLPG mappers.
  hmm::MapperOptions options;
  options.states = o.states;
  options.mixtures = 1;
  options.covariance = hmm::CovarianceType::full;
  options.training.max_iterations = 300;
  options.training.tolerance = 1e-7;
  options.training.threads = o.threads;
  options.initialization.seed = o.seed;
  options.method = hmm::MappingMethod::rhmm;
  r.rhmm = hmm::train_mapper(audio, visual, options, {}, &r.rhmm_training);
  options.method = hmm::MappingMethod::lms;
  r.joint = hmm::train_mapper(audio, visual, options, {}, &r.joint_training);
  options.method = hmm::MappingMethod::lms_mlpg;
  r.trajectory = hmm::train_mapper(audio, visual, options, {}, &r.trajectory_training);

  // Synthesis and scores.
  const double test_roughness = features::roughness(r.test.visual);
  for (auto method : hmm::kMappingMethods) {
    hmm::CrossModalHmm mapper = !hmm::is_joint(method) ? r.rhmm : hmm::is_trajectory(method) ? r.trajectory : r.joint;
    mapper.method = method;
    SyntheticMethodResult m;
    m.method = method;
    m.predictions = mapper.synthesize(test_audio, o.threads, &m.reports);
    m.evaluation = features::evaluate(m.predictions, r.test.visual);
    m.roughness = test_roughness > 0.0 ? features::roughness(m.predictions) / test_roughness
                                      : std::numeric_limits<double>::quiet_NaN();
    r.methods.push_back(std::move(m));
  }
  return r;
}

}  // namespace avmap::pipeline
