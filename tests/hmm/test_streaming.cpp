// Fixed-lag synthesis: a lag as long as the utterance is offline synthesis
// bit for bit; every frame comes out exactly once, in order, `lag` frames
// after it went in; a short lag costs little accuracy on the synthetic
// experiment; the R-HMM window's boundary condition against a dense solve.
#include "avmap/hmm/streaming.hpp"

#include "avmap/features/metrics.hpp"
#include "avmap/features/synthetic.hpp"
#include "avmap/kernels/error.hpp"

#include <Eigen/Dense>
#include <catch2/catch.hpp>

using namespace avmap;
using namespace avmap::hmm;

namespace {

struct Trained {
  features::SyntheticSet train, test;
  CrossModalHmm mapper;
};

Trained trained(MappingMethod method, int mixtures = 1) {
  features::SyntheticOptions g;
  g.sequences = 6;
  Trained t;
  t.train = features::make_synthetic(g);
  g.seed += 1;
  g.sequences = 2;
  t.test = features::make_synthetic(g);
  MapperOptions o;
  o.method = method;
  o.mixtures = mixtures;
  t.mapper = train_mapper(SequenceSet::concatenate(t.train.audio), SequenceSet::concatenate(t.train.visual), o);
  return t;
}

// The stream's output for one sequence, checking that frames come out `lag` after they go in.
RowMatrix stream(const CrossModalHmm& m, const RowMatrix& audio, int lag) {
  StreamingSynthesizer s(m, lag);
  RowMatrix out(audio.rows(), m.visual_dim);
  Eigen::Index done = 0;
  for (Eigen::Index t = 0; t < audio.rows(); ++t) {
    s.push({audio.row(t).data(), std::size_t(audio.cols())});
    const RowMatrix got = s.take();
    CHECK(got.rows() == (t >= lag ? 1 : 0));
    if (got.rows()) out.middleRows(done, got.rows()) = got;
    done += got.rows();
  }
  s.finish();
  const RowMatrix rest = s.take();
  REQUIRE(done + rest.rows() == audio.rows());
  out.bottomRows(rest.rows()) = rest;
  CHECK(s.frames_out() == audio.rows());
  return out;
}

double mean_cc(const RowMatrix& predicted, const RowMatrix& truth) { return features::score(predicted, truth).correlation.mean(); }

}  // namespace

TEST_CASE("a lag as long as the utterance streams offline synthesis bit for bit", "[hmm][streaming]") {
  for (MappingMethod method : kMappingMethods) {
    CAPTURE(to_string(method));
    const Trained t = trained(method);
    const RowMatrix& audio = t.test.audio[0];
    const RowMatrix offline = t.mapper.synthesize(audio);
    for (int lag : {int(audio.rows()), int(audio.rows()) + 7}) CHECK(stream(t.mapper, audio, lag) == offline);
  }
}

TEST_CASE("a short lag decides every frame once and stays close to offline synthesis", "[hmm][streaming]") {
  for (MappingMethod method : kMappingMethods) {
    CAPTURE(to_string(method));
    const Trained t = trained(method, method == MappingMethod::rhmm ? 2 : 1);
    for (std::size_t s = 0; s < t.test.audio.size(); ++s) {
      const RowMatrix& audio = t.test.audio[s];
      const RowMatrix offline = t.mapper.synthesize(audio);
      const double offline_cc = mean_cc(offline, t.test.visual[s]);
      for (int lag : {0, 3, 10}) {
        CAPTURE(lag);
        const RowMatrix streamed = stream(t.mapper, audio, lag);
        REQUIRE(streamed.allFinite());
        // The synthetic experiment's trajectories are slow: a few frames of look-ahead recover most of it.
        const double cc = mean_cc(streamed, t.test.visual[s]);
        CHECK(cc > (lag == 0 ? 0.5 : 0.8) * offline_cc);
      }
    }
  }
}

TEST_CASE("the R-HMM window with a fixed previous frame solves its normal equations", "[hmm][streaming]") {
  const Trained t = trained(MappingMethod::rhmm);
  const GmmHmm& model = t.mapper.visual;
  const int kv = model.dim / 2;
  const std::vector<int> components = {0, 3, 3, 1, 5, 2, 2};
  Eigen::RowVectorXd previous(kv);
  previous.setLinSpaced(-0.5, 0.7);
  const RowMatrix v = smooth_trajectory(model, components, previous);
  // Dense: minimise Σ_t ([v_t; v_t − v_{t−1}] − μ)ᵀ P ([v_t; v_t − v_{t−1}] − μ), v_{−1} = previous.
  const Eigen::Index n = Eigen::Index(components.size()) * kv;
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd r = Eigen::VectorXd::Zero(n);
  for (std::size_t t = 0; t < components.size(); ++t) {
    const int k = components[t];
    const Eigen::MatrixXd p = model.covariance_of(k).inverse();
    Eigen::MatrixXd w = Eigen::MatrixXd::Zero(2 * kv, n);  // o_t = W v + c
    Eigen::VectorXd c = Eigen::VectorXd::Zero(2 * kv);
    const Eigen::Index at = Eigen::Index(t) * kv;
    w.block(0, at, kv, kv).setIdentity();
    w.block(kv, at, kv, kv).setIdentity();
    if (t > 0) w.block(kv, at - kv, kv, kv) = -Eigen::MatrixXd::Identity(kv, kv);
    else c.tail(kv) = -previous.transpose();
    h += w.transpose() * p * w;
    r += w.transpose() * p * (model.means.col(k) - c);
  }
  const Eigen::VectorXd dense = h.ldlt().solve(r);
  CHECK((Eigen::Map<const Eigen::VectorXd>(v.data(), n) - dense).cwiseAbs().maxCoeff() < 1e-8);
}

TEST_CASE("streaming rejects frames of the wrong size, non-finite values and a negative lag", "[hmm][streaming]") {
  const Trained t = trained(MappingMethod::lms);
  CHECK_THROWS_WITH(StreamingSynthesizer(t.mapper, -1), Catch::Contains("at least 0"));
  StreamingSynthesizer s(t.mapper, 2);
  const std::vector<double> wrong(std::size_t(t.mapper.audio_dim + 1), 0.0);
  CHECK_THROWS_WITH(s.push(wrong), Catch::Contains("expects"));
  std::vector<double> bad(std::size_t(t.mapper.audio_dim), 0.0);
  bad[0] = std::nan("");
  CHECK_THROWS_WITH(s.push(bad), Catch::Contains("non-finite"));
  s.finish();
  CHECK(s.take().rows() == 0);
}
