// The paper's synthetic experiment (Fu et al. 2005 §III) as `avmap synthetic` runs it.
#include "avmap/pipeline/synthetic_experiment.hpp"

#include <catch2/catch.hpp>

using namespace avmap;
using namespace avmap::pipeline;

namespace {
struct Scores {
  double cc[5], nmse[5], roughness[5];  // R-HMM, LMS-HMM, HMMI, lms-mlpg, hmmi-mlpg
};
Scores run(const SyntheticCase& c) {
  const SyntheticCaseResult r = run_synthetic_case(c);
  REQUIRE(r.methods.size() == 5);
  Scores s;
  for (int i = 0; i < 5; ++i) {
    s.cc[i] = r.methods[std::size_t(i)].evaluation.pooled.correlation.mean();
    s.nmse[i] = r.methods[std::size_t(i)].evaluation.pooled.nmse.mean();
    s.roughness[i] = r.methods[std::size_t(i)].roughness;
  }
  CHECK(r.methods[0].method == hmm::MappingMethod::rhmm);
  CHECK(r.methods[2].method == hmm::MappingMethod::hmmi);
  CHECK(r.methods[4].method == hmm::MappingMethod::hmmi_mlpg);
  return s;
}
}  // namespace

TEST_CASE("synthetic data: all methods map 1:1 and 2:1 — one-to-many 1:2 defeats them", "[pipeline][synthetic]") {
  const auto cases = paper_synthetic_cases();
  REQUIRE(cases.size() == 4);
  const Scores one = run(cases[0]), two = run(cases[1]), half = run(cases[2]), half_no_switch = run(cases[3]);
  for (const Scores* e : {&one, &two}) {
    CHECK(e->cc[0] > 0.95);
    CHECK(e->cc[1] > 0.9);
    CHECK(e->cc[2] > 0.9);
    CHECK(e->cc[3] > 0.9);
    CHECK(e->cc[4] > 0.9);
    // The trajectory methods model Δv: smoother than the frame-wise LMS-HMM and HMMI.
    CHECK(e->roughness[3] < e->roughness[1]);
    CHECK(e->roughness[4] < e->roughness[2]);
  }
  // LMS-HMM and HMMI fail on 1:2. R-HMM's Viterbi recovers the video phase
  // from circle switches (which happen only at the junction); without
  // switches in the test audio the phase is unobservable and it fails too.
  CHECK(half.cc[1] < 0.7);
  CHECK(half.cc[2] < 0.7);
  CHECK(half_no_switch.cc[0] < 0.7);
  CHECK(half_no_switch.cc[1] < 0.7);
  // HMMI starts from LMS-HMM and only raises log p(a, v̂): its error is at most LMS-HMM's on 1:1.
  CHECK(one.nmse[2] <= one.nmse[1] * (1.0 + 1e-9));
}

TEST_CASE("the synthetic experiment's roughness is relative to the test video's", "[pipeline][synthetic]") {
  SyntheticExperimentOptions o;
  o.train_sequences = 8;
  o.test_sequences = 2;
  o.length = 100;
  const SyntheticCaseResult r = run_synthetic_case(paper_synthetic_cases()[0], o);
  for (const auto& m : r.methods) {
    CHECK(m.roughness == Approx(features::roughness(m.predictions) / features::roughness(r.test.visual)));
    CHECK(m.predictions.size() == 2);
  }
  o.states = 0;
  CHECK_THROWS_WITH(run_synthetic_case(paper_synthetic_cases()[0], o), Catch::Contains("at least 1"));
}
