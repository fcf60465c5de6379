// The cross-modal mappers: the trajectory solve against a dense solve, the
// LMS-HMM regression against Monte Carlo, the HMMI M-step against finite
// differences; several mixtures, parallel synthesis and bad input. The
// paper's synthetic experiment is in tests/pipeline/test_synthetic_experiment.cpp.
#include "avmap/hmm/cross_modal.hpp"

#include "avmap/features/metrics.hpp"
#include "avmap/features/synthetic.hpp"
#include "avmap/hmm/emissions.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/gaussian.hpp"
#include "test_support.hpp"

#include <Eigen/Dense>
#include <catch2/catch.hpp>

using namespace avmap;
using namespace avmap::hmm;

namespace {
SequenceSet to_set(const std::vector<RowMatrix>& parts) { return SequenceSet::concatenate(parts); }

// Σ_t Σ_k γ_t(k) log N([a_t; v_t]; μ_k, U_k): Baum's auxiliary function in v.
double auxiliary(const GmmHmm& joint, const RowMatrix& audio, const RowMatrix& visual, const RowMatrix& gamma) {
  double q = 0.0;
  for (Eigen::Index t = 0; t < audio.rows(); ++t) {
    Eigen::VectorXd o(joint.dim);
    o << audio.row(t).transpose(), visual.row(t).transpose();
    for (int k = 0; k < joint.components(); ++k)
      q += gamma(t, k) * kernels::reference::gaussian_log_density(o, joint.means.col(k), joint.covariance_of(k));
  }
  return q;
}

// Training sequences of the synthetic experiment's default seed, and 3 test sequences of another.
struct SyntheticSplit {
  features::SyntheticSet train, test;
};
SyntheticSplit synthetic_split(int train_sequences, std::uint64_t test_seed) {
  features::SyntheticOptions g;
  g.sequences = train_sequences;
  SyntheticSplit s{features::make_synthetic(g), {}};
  g.seed = test_seed;
  g.sequences = 3;
  s.test = features::make_synthetic(g);
  return s;
}

// Finite differences of q at `best` along each coordinate of frames {0, 13, 39}: a zero gradient and a
// maximum (q(best) = q_best).
template <class Q>
void check_maximum(const Q& q, const RowMatrix& best, double q_best) {
  const double eps = 1e-4;
  for (Eigen::Index t : {0, 13, 39})
    for (Eigen::Index i = 0; i < best.cols(); ++i) {
      RowMatrix plus = best, minus = best;
      plus(t, i) += eps;
      minus(t, i) -= eps;
      const double qp = q(plus), qm = q(minus);
      CHECK(std::abs(qp - qm) / (2 * eps) < 1e-5);
      CHECK(qp < q_best);
      CHECK(qm < q_best);
    }
}

// EM's log-likelihoods never decrease (beyond 1e-9 relative rounding).
void check_monotone(const HmmiResult& r) {
  REQUIRE(r.log_likelihoods.size() >= 2);
  for (std::size_t i = 1; i < r.log_likelihoods.size(); ++i)
    CHECK(r.log_likelihoods[i] >= r.log_likelihoods[i - 1] - 1e-9 * std::abs(r.log_likelihoods[i - 1]));
}

// Posteriors: positive rows summing to one.
RowMatrix random_posteriors(Eigen::Index t_count, int components, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.01, 1.0);
  RowMatrix g(t_count, components);
  for (Eigen::Index i = 0; i < g.size(); ++i) g.data()[i] = std::pow(u(rng), 4.0);
  g.array().colwise() /= g.rowwise().sum().array();
  return g;
}

// W of y = W v: y_t = [v_t; v_t − v_{t−1}] (Δv_0 = 0), dense (2TK × TK).
Eigen::MatrixXd delta_operator(int t_count, int kv) {
  const int n = t_count * kv;
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(2 * n, n);
  for (int t = 0; t < t_count; ++t) {
    w.block(2 * kv * t, kv * t, kv, kv).setIdentity();
    if (t > 0) {
      w.block(2 * kv * t + kv, kv * t, kv, kv).setIdentity();
      w.block(2 * kv * t + kv, kv * (t - 1), kv, kv) = -Eigen::MatrixXd::Identity(kv, kv);
    }
  }
  return w;
}

}  // namespace

TEST_CASE("the R-HMM trajectory equals a dense solve of the normal equations", "[hmm][cross_modal]") {
  std::mt19937_64 rng(61);
  const int kv = 2;
  const GmmHmm model = test::random_model(3, 2, 2 * kv, CovarianceType::full, rng, 1.0);
  for (int t_count : {1, 2, 7}) {
    std::vector<int> components(static_cast<std::size_t>(t_count));
    for (auto& c : components) c = std::uniform_int_distribution<int>(0, model.components() - 1)(rng);
    const RowMatrix v = smooth_trajectory(model, components);
    // Dense: o = W v with o_t = [v_t; v_t − v_{t−1}] (Δv_0 = 0), P block diagonal.
    const int n = t_count * kv;
    const Eigen::MatrixXd w = delta_operator(t_count, kv);
    Eigen::MatrixXd p = Eigen::MatrixXd::Zero(2 * n, 2 * n);
    Eigen::VectorXd mu(2 * n);
    for (int t = 0; t < t_count; ++t) {
      const int k = components[std::size_t(t)];
      p.block(2 * kv * t, 2 * kv * t, 2 * kv, 2 * kv) = model.covariance_of(k).inverse();
      mu.segment(2 * kv * t, 2 * kv) = model.means.col(k);
    }
    const Eigen::VectorXd dense = (w.transpose() * p * w).ldlt().solve(w.transpose() * p * mu);
    const Eigen::VectorXd ours = Eigen::Map<const Eigen::VectorXd>(v.data(), n);
    CHECK((ours - dense).norm() <= 1e-10 * (1.0 + dense.norm()));
  }
}

TEST_CASE("the LMS-HMM estimate equals a Monte-Carlo conditional expectation", "[hmm][cross_modal]") {
  // One state, two mixtures, 1-D audio and 2-D video.
  std::mt19937_64 rng(62);
  GmmHmm joint = make_model(1, 2, 3, CovarianceType::full, Topology::ergodic);
  joint.log_weights << std::log(0.3), std::log(0.7);
  joint.means << 0.0, 1.0, 1.0, -1.0, 2.0, 0.5;
  joint.covariances[0] << 1.0, 0.6, -0.3, 0.6, 1.0, 0.1, -0.3, 0.1, 0.8;
  joint.covariances[1] << 0.5, -0.2, 0.25, -0.2, 0.7, 0.0, 0.25, 0.0, 0.6;
  const double a0 = 0.4, h = 0.01;
  // Nadaraya-Watson: E[v | a ≈ a0] from joint samples, box kernel of half-width h.
  const auto samples = hmm::sample(joint, 2000000, rng);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  double count = 0.0;
  for (Eigen::Index t = 0; t < samples.frames.rows(); ++t)
    if (std::abs(samples.frames(t, 0) - a0) < h) sum += samples.frames.row(t).tail(2).transpose(), count += 1.0;
  REQUIRE(count > 5000);
  const Eigen::Vector2d monte_carlo = sum / count;
  RowMatrix audio(1, 1);
  audio << a0;
  const std::vector<int> states = {0};
  const RowMatrix estimate = conditional_mean(joint, 1, audio, states);
  // Standard error ≈ σ_v / √count ≈ 0.01; allow 4 of them.
  CHECK(std::abs(estimate(0, 0) - monte_carlo(0)) < 0.04);
  CHECK(std::abs(estimate(0, 1) - monte_carlo(1)) < 0.04);
}

TEST_CASE("one HMMI M-step maximises the auxiliary function, and HMMI never lowers log p(a, v)", "[hmm][cross_modal]") {
  std::mt19937_64 rng(63);
  const int d = 3, kv = 2;
  const GmmHmm joint = test::random_model(4, 2, d + kv, CovarianceType::full, rng, 1.5);
  const auto seq = hmm::sample(joint, 40, rng);
  const RowMatrix audio = seq.frames.leftCols(d);
  RowMatrix start = seq.frames.rightCols(kv);
  std::normal_distribution<double> normal;
  for (Eigen::Index i = 0; i < start.size(); ++i) start.data()[i] += 0.5 * normal(rng);
  // E-step on [a; v0].
  RowMatrix frames(40, d + kv);
  frames << audio, start;
  RowMatrix gamma(40, joint.components()), states(40, joint.states);
  Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(joint.states, joint.states);
  test::Scratch w;
  Emissions(joint).log_joint(frames, gamma, w);
  REQUIRE_FALSE(forward_backward(make_chain(joint), joint.mixtures, gamma, states, counts, w).underflow);
  const RowMatrix best = hmmi_m_step(joint, d, audio, gamma);
  const double q = auxiliary(joint, audio, best, gamma);
  CHECK(q >= auxiliary(joint, audio, start, gamma));
  // Finite differences: a zero gradient and a maximum along every coordinate.
  check_maximum([&](const RowMatrix& v) { return auxiliary(joint, audio, v, gamma); }, best, q);
  const HmmiResult r = hmmi_refine(joint, d, audio, start, {100, 1e-12});
  check_monotone(r);
  CHECK(r.iterations == int(r.log_likelihoods.size()) - 1);
}

TEST_CASE("R-HMM works with several mixtures per state", "[hmm][cross_modal]") {
  const auto [train, test] = synthetic_split(15, 99);
  MapperOptions o;
  o.method = MappingMethod::rhmm;
  o.states = 6;
  o.mixtures = 2;
  o.initialization.seed = 2;
  const CrossModalHmm m = train_mapper(to_set(train.audio), to_set(train.visual), o);
  const auto e = features::evaluate(m.synthesize(to_set(test.audio)), test.visual);
  CHECK(e.pooled.correlation.mean() > 0.9);
}

TEST_CASE("parallel synthesis equals one-by-one synthesis", "[hmm][cross_modal]") {
  features::SyntheticOptions g;
  g.sequences = 6;
  const auto data = features::make_synthetic(g);
  MapperOptions o;
  o.method = MappingMethod::hmmi;
  const CrossModalHmm m = train_mapper(to_set(data.audio), to_set(data.visual), o);
  const SequenceSet audio = to_set(data.audio);
  const auto all = m.synthesize(audio, 2);
  for (Eigen::Index s = 0; s < audio.size(); ++s) CHECK(all[std::size_t(s)] == m.synthesize(audio.sequence(s)));
}

TEST_CASE("mismatched, empty and wrongly shaped mapper input gets clear errors", "[hmm][cross_modal]") {
  features::SyntheticOptions g;
  g.sequences = 3;
  g.length = 50;
  const auto data = features::make_synthetic(g);
  const SequenceSet audio = to_set(data.audio);
  std::vector<RowMatrix> short_visual = data.visual;
  short_visual[1] = short_visual[1].topRows(49).eval();  // eval: the source is the destination
  MapperOptions o;
  o.states = 3;
  CHECK_THROWS_WITH(train_mapper(audio, to_set(short_visual), o),
                    Catch::Contains("sequence 1: audio has 50 frames, video 49"));
  CHECK_THROWS_WITH(train_mapper(audio, to_set({data.visual[0]}), o), Catch::Contains("3 audio sequences but 1 visual"));
  CHECK_THROWS_AS(SequenceSet(RowMatrix(0, 2), {0}), avmap::Error);
  const CrossModalHmm m = train_mapper(audio, to_set(data.visual), o);
  CHECK_THROWS_WITH(m.synthesize(RowMatrix::Zero(10, 3)), Catch::Contains("audio has 3 dimensions, the model expects 2"));
  CHECK_THROWS_WITH(m.synthesize(RowMatrix::Zero(0, 2)), Catch::Contains("empty"));
}

TEST_CASE("HMMI's once-per-sentence audio part gives the joint model's likelihood", "[hmm][cross_modal]") {
  // log p(a, v0 | λ) of HMMI's first E-step, whose audio part is computed once (S_k, P^va_k), against
  // the forward-backward score of [a; v0] under the joint model's own densities, full and diagonal.
  for (auto covariance : {CovarianceType::full, CovarianceType::diagonal}) {
    CAPTURE(to_string(covariance));
    std::mt19937_64 rng(11);
    const int d = 5, kv = 3;
    const GmmHmm joint = test::random_model(4, 2, d + kv, covariance, rng, 1.5);
    const auto seq = hmm::sample(joint, 60, rng);
    const RowMatrix audio = seq.frames.leftCols(d), start = seq.frames.rightCols(kv);
    const HmmiResult r = hmmi_refine(joint, d, audio, start, {0, 0.0});
    const double direct = score(joint, SequenceSet(RowMatrix(seq.frames), {60}), 1).front();
    CHECK(r.log_likelihoods.front() == Approx(direct).epsilon(1e-11));
  }
}

TEST_CASE("a prepared mapper synthesises what an unprepared one does, and copies share the preparation", "[hmm][cross_modal]") {
  features::SyntheticOptions g;
  g.sequences = 6;
  const auto data = features::make_synthetic(g);
  const SequenceSet audio = to_set(data.audio);
  for (auto method : kMappingMethods) {
    CAPTURE(to_string(method));
    MapperOptions o;
    o.method = method;
    o.states = 4;
    o.mixtures = 2;
    const CrossModalHmm prepared = train_mapper(audio, to_set(data.visual), o);
    REQUIRE(prepared.synthesis_cache);
    CrossModalHmm bare = prepared;
    CHECK(bare.synthesis_cache == prepared.synthesis_cache);
    bare.synthesis_cache.reset();
    for (Eigen::Index s = 0; s < audio.size(); ++s) CHECK(prepared.synthesize(audio.sequence(s)) == bare.synthesize(audio.sequence(s)));
    if (method == MappingMethod::lms) {  // an LMS-HMM mapper's preparation serves HMMI, which shares its model
      CrossModalHmm as_hmmi = prepared;
      as_hmmi.method = MappingMethod::hmmi;
      const RowMatrix start = prepared.synthesize(audio.sequence(0));
      CHECK(as_hmmi.synthesize(audio.sequence(0)) == as_hmmi.fine_tune(audio.sequence(0), start).visual);
      CHECK(as_hmmi.fine_tune(audio.sequence(0), start).visual ==
            hmmi_refine(prepared.joint, prepared.audio_dim, audio.sequence(0), start, prepared.hmmi).visual);
    }
    if (method == MappingMethod::lms_mlpg) {  // and lms-mlpg's serves hmmi-mlpg
      CrossModalHmm as_hmmi = prepared;
      as_hmmi.method = MappingMethod::hmmi_mlpg;
      const RowMatrix start = prepared.synthesize(audio.sequence(0));
      CHECK(as_hmmi.synthesize(audio.sequence(0)) == as_hmmi.fine_tune(audio.sequence(0), start).visual);
      CHECK(as_hmmi.synthesis_cache == prepared.synthesis_cache);
      CrossModalHmm wrong = prepared;
      wrong.method = MappingMethod::lms;  // a trajectory model is not LMS-HMM's
      CHECK_THROWS_WITH(validate(wrong, "check"), Catch::Contains("joint model has dimension"));
    }
  }
}

TEST_CASE("the MLPG trajectory equals a dense solve of SPEC 1.5's conditional-Gaussian system", "[hmm][cross_modal][mlpg]") {
  // (Wᵀ P̄ W) v = Wᵀ b̄, P̄_t = Σ_k γ D_k⁻¹, b̄_t = Σ_k γ D_k⁻¹ E_tk, from the conditional Gaussians of
  // y = [v; Δv] given a computed here from the covariances (the code goes through the joint precision).
  std::mt19937_64 rng(64);
  const int d = 3, kv = 2, ky = 2 * kv;
  const GmmHmm joint = test::random_model(3, 2, d + ky, CovarianceType::full, rng, 1.0);
  std::normal_distribution<double> normal;
  for (int t_count : {1, 2, 9}) {
    CAPTURE(t_count);
    RowMatrix audio(t_count, d);
    for (Eigen::Index i = 0; i < audio.size(); ++i) audio.data()[i] = normal(rng);
    const RowMatrix gamma = random_posteriors(t_count, joint.components(), rng);
    const RowMatrix v = mlpg_trajectory(joint, d, audio, gamma);
    REQUIRE(v.rows() == t_count);
    REQUIRE(v.cols() == kv);
    const int n = t_count * kv;
    Eigen::MatrixXd p = Eigen::MatrixXd::Zero(2 * n, 2 * n);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(2 * n);
    for (int t = 0; t < t_count; ++t)
      for (int k = 0; k < joint.components(); ++k) {
        const Eigen::MatrixXd u = joint.covariance_of(k);
        const Eigen::MatrixXd gain = u.block(d, 0, ky, d) * u.topLeftCorner(d, d).inverse();
        const Eigen::VectorXd e = joint.means.col(k).tail(ky) + gain * (audio.row(t).transpose() - joint.means.col(k).head(d));
        const Eigen::MatrixXd precision = (u.bottomRightCorner(ky, ky) - gain * u.block(0, d, d, ky)).inverse();
        p.block(ky * t, ky * t, ky, ky) += gamma(t, k) * precision;
        b.segment(ky * t, ky) += gamma(t, k) * precision * e;
      }
    const Eigen::MatrixXd w = delta_operator(t_count, kv);
    const Eigen::VectorXd dense = (w.transpose() * p * w).ldlt().solve(w.transpose() * b);
    const Eigen::VectorXd ours = Eigen::Map<const Eigen::VectorXd>(v.data(), n);
    CHECK((ours - dense).norm() <= 1e-10 * (1.0 + dense.norm()));
  }
}

TEST_CASE("the MLPG M-step maximises the auxiliary function, and hmmi-mlpg never lowers log p(a, Wv)", "[hmm][cross_modal][mlpg]") {
  std::mt19937_64 rng(65);
  const int d = 3, kv = 2;
  const GmmHmm joint = test::random_model(4, 2, d + 2 * kv, CovarianceType::full, rng, 1.5);
  const auto seq = hmm::sample(joint, 40, rng);
  const RowMatrix audio = seq.frames.leftCols(d);
  RowMatrix start = seq.frames.middleCols(d, kv);
  std::normal_distribution<double> normal;
  for (Eigen::Index i = 0; i < start.size(); ++i) start.data()[i] += 0.5 * normal(rng);
  const RowMatrix gamma = random_posteriors(40, joint.components(), rng);
  const RowMatrix best = mlpg_trajectory(joint, d, audio, gamma);
  const double q = auxiliary(joint, audio, with_deltas(best), gamma);
  CHECK(q >= auxiliary(joint, audio, with_deltas(start), gamma));
  // Finite differences in v (each v_t enters y_t and Δv_{t+1}): a zero gradient and a maximum.
  check_maximum([&](const RowMatrix& v) { return auxiliary(joint, audio, with_deltas(v), gamma); }, best, q);
  const HmmiResult r = mlpg_refine(joint, d, audio, start, {100, 1e-12});
  check_monotone(r);
  CHECK(r.log_likelihoods.back() > r.log_likelihoods.front());
  // Its first E-step scores [a; W start] under the joint model's own densities.
  RowMatrix observed(40, d + 2 * kv);
  observed << audio, with_deltas(start);
  CHECK(r.log_likelihoods.front() == Approx(score(joint, SequenceSet(std::move(observed), {40}), 1).front()).epsilon(1e-11));
  CHECK_THROWS_WITH(mlpg_refine(joint, d + 1, RowMatrix::Zero(5, d + 1), RowMatrix::Zero(5, kv), {}), Catch::Contains("[a; v; Δv]"));
  CHECK_THROWS_WITH(mlpg_trajectory(joint, d, audio, gamma.topRows(3)), Catch::Contains("posteriors are 3×8"));
}

TEST_CASE("lms-mlpg is the trajectory of the audio Viterbi components, hmmi-mlpg its EM, and both are smoother than LMS-HMM",
          "[hmm][cross_modal][mlpg]") {
  const auto [train, test] = synthetic_split(12, 98);
  MapperOptions o;
  o.method = MappingMethod::lms_mlpg;
  o.states = 8;
  o.initialization.seed = 3;
  const CrossModalHmm m = train_mapper(to_set(train.audio), to_set(train.visual), o);
  REQUIRE(m.joint.dim == 2 + 2 * 2);
  const SequenceSet audio = to_set(test.audio);
  const RowMatrix a = audio.sequence(0);
  // lms-mlpg against its building blocks.
  RowMatrix log_joint(a.rows(), m.audio.components());
  test::Scratch w;
  Emissions(m.audio).log_joint(a, log_joint, w);
  const ViterbiPath path = viterbi(make_chain(m.audio), m.audio.mixtures, log_joint);
  RowMatrix one_hot = RowMatrix::Zero(a.rows(), m.joint.components());
  for (Eigen::Index t = 0; t < a.rows(); ++t) one_hot(t, path.states[std::size_t(t)] * m.joint.mixtures + path.components[std::size_t(t)]) = 1.0;
  const RowMatrix lms_mlpg = m.synthesize(a);
  CHECK((lms_mlpg - mlpg_trajectory(m.joint, m.audio_dim, a, one_hot)).norm() <= 1e-12 * lms_mlpg.norm());
  // hmmi-mlpg from it, with the mapper's options.
  CrossModalHmm refining = m;
  refining.method = MappingMethod::hmmi_mlpg;
  SynthesisReport report;
  const RowMatrix hmmi_mlpg = refining.synthesize(a, &report);
  CHECK(hmmi_mlpg == mlpg_refine(m.joint, m.audio_dim, a, lms_mlpg, m.hmmi).visual);
  CHECK(report.hmmi_decreases == 0);
  CHECK(report.log_likelihoods.size() == std::size_t(report.hmmi_iterations) + 1);
  // Accuracy and smoothness against the frame-wise LMS-HMM on the same data.
  o.method = MappingMethod::lms;
  const CrossModalHmm lms = train_mapper(to_set(train.audio), to_set(train.visual), o);
  const auto frame_wise = lms.synthesize(audio), trajectories = m.synthesize(audio), refined = refining.synthesize(audio);
  CHECK(features::evaluate(trajectories, test.visual).pooled.correlation.mean() > 0.9);
  CHECK(features::evaluate(refined, test.visual).pooled.correlation.mean() > 0.9);
  CHECK(features::roughness(trajectories) < features::roughness(frame_wise));
  CHECK(features::roughness(refined) < features::roughness(frame_wise));
}
