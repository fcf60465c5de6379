// Forward-backward and Viterbi against brute-force enumeration of all state
// paths, the log-domain reference, and a 100,000-frame sequence.
#include "avmap/hmm/forward_backward.hpp"

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/emissions.hpp"
#include "avmap/kernels/gaussian.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <utility>
#include <span>

using namespace avmap;
using namespace avmap::hmm;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

// l_t(k) = log c_k + log N(x_t; k) by a per-frame LLT solve (independent of
// the batched kernels).
RowMatrix direct_log_joint(const GmmHmm& model, const RowMatrix& frames) {
  RowMatrix out(frames.rows(), model.components());
  for (Eigen::Index t = 0; t < frames.rows(); ++t)
    for (int k = 0; k < model.components(); ++k)
      out(t, k) = model.log_weights(k / model.mixtures, k % model.mixtures) +
                  kernels::reference::gaussian_log_density(frames.row(t).transpose(), model.means.col(k),
                                                           model.covariance_of(k));
  return out;
}

struct Enumeration {
  double log_likelihood = -kInf;
  RowMatrix state_posteriors;
  Eigen::MatrixXd transitions;
  std::vector<int> best_path;
  double best_log_probability = -kInf;
};

Enumeration enumerate(const GmmHmm& model, const RowMatrix& log_joint) {
  const int n = model.states, m = model.mixtures;
  const int t_count = int(log_joint.rows());
  RowMatrix log_b(t_count, n);
  for (int t = 0; t < t_count; ++t)
    for (int j = 0; j < n; ++j) {
      double s = 0.0;
      for (int c = 0; c < m; ++c) s += std::exp(log_joint(t, j * m + c));
      log_b(t, j) = std::log(s);
    }
  std::vector<int> q(std::size_t(t_count), 0);
  std::vector<double> log_p;
  std::vector<std::vector<int>> paths;
  while (true) {
    double lp = model.log_initial(q[0]) + log_b(0, q[0]);
    for (int t = 1; t < t_count; ++t) lp += model.log_transition(q[t - 1], q[t]) + log_b(t, q[t]);
    log_p.push_back(lp);
    paths.push_back(q);
    int pos = 0;
    while (pos < t_count && ++q[std::size_t(pos)] == n) q[std::size_t(pos++)] = 0;
    if (pos == t_count) break;
  }
  Enumeration e;
  double mx = -kInf;
  for (double v : log_p) mx = std::max(mx, v);
  double total = 0.0;
  for (double v : log_p) total += std::exp(v - mx);
  e.log_likelihood = mx + std::log(total);
  e.state_posteriors = RowMatrix::Zero(t_count, n);
  e.transitions = Eigen::MatrixXd::Zero(n, n);
  for (std::size_t p = 0; p < paths.size(); ++p) {
    const double w = std::exp(log_p[p] - e.log_likelihood);
    for (int t = 0; t < t_count; ++t) e.state_posteriors(t, paths[p][std::size_t(t)]) += w;
    for (int t = 1; t < t_count; ++t) e.transitions(paths[p][std::size_t(t - 1)], paths[p][std::size_t(t)]) += w;
    if (log_p[p] > e.best_log_probability) {
      e.best_log_probability = log_p[p];
      e.best_path = paths[p];
    }
  }
  return e;
}

void check_against_enumeration(const GmmHmm& model, const RowMatrix& frames) {
  const Chain chain = make_chain(model);
  const RowMatrix log_joint = direct_log_joint(model, frames);
  const Enumeration truth = enumerate(model, log_joint);
  test::Scratch w;
  for (bool scaled : {true, false}) {
    INFO((scaled ? "scaled recursion" : "log-domain reference"));
    RowMatrix posteriors = log_joint;
    RowMatrix states(frames.rows(), model.states);
    Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(model.states, model.states);
    const ForwardBackwardResult r =
        scaled ? forward_backward(chain, model.mixtures, posteriors, states, counts, w)
               : reference::forward_backward(chain, model.mixtures, posteriors, states, counts);
    REQUIRE_FALSE(r.underflow);
    CHECK(r.log_likelihood == Approx(truth.log_likelihood).epsilon(1e-12));
    CHECK((states - truth.state_posteriors).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((counts - truth.transitions).cwiseAbs().maxCoeff() < 1e-12);
    for (Eigen::Index t = 0; t < frames.rows(); ++t) {
      CHECK(states.row(t).sum() == Approx(1.0).epsilon(1e-13));
      CHECK(posteriors.row(t).sum() == Approx(1.0).epsilon(1e-13));
      // Component posteriors of a state sum to its state posterior.
      for (int j = 0; j < model.states; ++j)
        CHECK(posteriors.row(t).segment(j * model.mixtures, model.mixtures).sum() ==
              Approx(states(t, j)).margin(1e-13));
    }
  }
  const ViterbiPath path = viterbi(chain, model.mixtures, log_joint);
  CHECK(path.log_probability == Approx(truth.best_log_probability).epsilon(1e-12));
  CHECK(std::vector<int>(path.states.begin(), path.states.end()) == truth.best_path);
}
}  // namespace

TEST_CASE("forward-backward and Viterbi equal enumeration of all paths (ergodic)", "[hmm][forward_backward]") {
  std::mt19937_64 rng(11);
  for (int m : {1, 2}) {
    const GmmHmm model = test::random_model(3, m, 2, CovarianceType::full, rng, 1.0);
    for (int t : {1, 2, 6}) {
      INFO("M = " << m << ", T = " << t);
      check_against_enumeration(model, hmm::sample(model, t, rng).frames);
    }
  }
}

TEST_CASE("forward-backward and Viterbi equal enumeration (left-to-right, -inf transitions)", "[hmm][forward_backward]") {
  std::mt19937_64 rng(12);
  GmmHmm model = test::random_model(3, 2, 2, CovarianceType::diagonal, rng, 1.0, Topology::left_to_right);
  check_against_enumeration(model, hmm::sample(model, 6, rng).frames);
}

TEST_CASE("a reachable state far from the frame's best state does not underflow", "[hmm][forward_backward]") {
  // Left-to-right, 1-D: the frames sit on state 2, which is unreachable at
  // t = 0, 1; states 0 and 1 see them thousands of nats away.
  GmmHmm model = make_model(3, 1, 1, CovarianceType::full, Topology::left_to_right);
  model.means << 0.0, 1.0, 100.0;
  RowMatrix frames = RowMatrix::Constant(8, 1, 100.0);
  const Chain chain = make_chain(model);
  test::Scratch w;
  Emissions emissions(model);
  RowMatrix log_joint(8, 3);
  emissions.log_joint(frames, log_joint, w);
  RowMatrix a = log_joint, b = log_joint, sa(8, 3), sb(8, 3);
  Eigen::MatrixXd ca = Eigen::MatrixXd::Zero(3, 3), cb = ca;
  const auto scaled = forward_backward(chain, 1, a, sa, ca, w);
  const auto ref = reference::forward_backward(chain, 1, b, sb, cb);
  REQUIRE_FALSE(scaled.underflow);
  CHECK(scaled.log_likelihood < -4000.0);
  CHECK(scaled.log_likelihood == Approx(ref.log_likelihood).epsilon(1e-13));
  CHECK((sa - sb).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((ca - cb).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("an impossible sequence is flagged by the scaled pass and is -inf in the log domain", "[hmm][forward_backward]") {
  GmmHmm model = make_model(2, 1, 1, CovarianceType::full, Topology::left_to_right);
  const Chain chain = make_chain(model);
  RowMatrix log_joint(3, 2);
  log_joint << 0.0, 0.0, -kInf, -kInf, 0.0, 0.0;
  RowMatrix a = log_joint, states(3, 2);
  Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(2, 2);
  test::Scratch w;
  CHECK(forward_backward(chain, 1, a, states, counts, w).underflow);
  a = log_joint;
  const auto ref = reference::forward_backward(chain, 1, a, states, counts);
  CHECK(ref.log_likelihood == -kInf);
}

TEST_CASE("forward-backward is stable on a 100,000-frame sequence", "[hmm][forward_backward]") {
  std::mt19937_64 rng(13);
  const GmmHmm model = test::random_model(4, 2, 3, CovarianceType::full, rng, 2.0);
  const RowMatrix frames = hmm::sample(model, 100000, rng).frames;
  test::Scratch w;
  Emissions emissions(model);
  RowMatrix log_joint(frames.rows(), model.components());
  emissions.log_joint(frames, log_joint, w);
  const Chain chain = make_chain(model);
  RowMatrix a = log_joint, b = log_joint, sa(frames.rows(), 4), sb(frames.rows(), 4);
  Eigen::MatrixXd ca = Eigen::MatrixXd::Zero(4, 4), cb = ca;
  const auto scaled = forward_backward(chain, 2, a, sa, ca, w);
  const auto ref = reference::forward_backward(chain, 2, b, sb, cb);
  REQUIRE_FALSE(scaled.underflow);
  REQUIRE(std::isfinite(scaled.log_likelihood));
  CHECK(scaled.log_likelihood < -1e5);
  CHECK(scaled.log_likelihood == Approx(ref.log_likelihood).epsilon(1e-11));
  CHECK(a.allFinite());
  CHECK((sa.rowwise().sum().array() - 1.0).abs().maxCoeff() < 1e-12);
  // The log-domain twin carries log α_t ~ −3e5 here, so its posteriors are
  // only good to ~1e-7 (ulp of the logs times the walk length).
  CHECK((sa - sb).cwiseAbs().maxCoeff() < 1e-6);
  CHECK(ca.sum() == Approx(99999.0).epsilon(1e-12));
  const ViterbiPath path = viterbi(chain, 2, log_joint);
  CHECK(std::isfinite(path.log_probability));
  CHECK(path.log_probability <= scaled.log_likelihood);
}

TEST_CASE("sequences in lock-step groups get bit for bit what each gets alone, whatever the company", "[hmm][forward_backward]") {
  std::mt19937_64 rng(14);
  for (int m : {1, 3}) {
    for (Topology topology : {Topology::ergodic, Topology::left_to_right}) {
      INFO("M = " << m << ", topology " << int(topology));
      const GmmHmm model = test::random_model(5, m, 3, CovarianceType::full, rng, 1.5, topology);
      const Chain chain = make_chain(model);
      Emissions emissions(model);
      test::Scratch w;
      // Lengths with ties, a single frame and ragged ends; one sequence the model cannot produce
      // (−inf everywhere at its second frame) underflows in any company.
      const std::vector<Eigen::Index> lengths = {37, 1, 12, 37, 5, 64, 2, 19, 3, 11};
      std::vector<RowMatrix> given;
      for (Eigen::Index length : lengths) {
        RowMatrix lj(length, model.components());
        emissions.log_joint(hmm::sample(model, length, rng).frames, lj, w);
        given.push_back(lj);
      }
      given[8].row(1).setConstant(-kInf);
      struct Alone {
        RowMatrix posteriors, states;
        Eigen::MatrixXd counts;
        ForwardBackwardResult result;
      };
      std::vector<Alone> alone;
      for (const RowMatrix& lj : given) {
        Alone a{lj, RowMatrix(lj.rows(), model.states), Eigen::MatrixXd::Zero(model.states, model.states), {}};
        a.result = forward_backward(chain, m, a.posteriors, a.states, a.counts, w);
        alone.push_back(std::move(a));
      }
      REQUIRE(alone[8].result.underflow);
      // Groups of every size, in shuffled orders.
      for (std::size_t size : {std::size_t(2), std::size_t(3), std::size_t(8)}) {
        std::vector<std::size_t> order(given.size());
        std::iota(order.begin(), order.end(), std::size_t(0));
        std::shuffle(order.begin(), order.end(), rng);
        for (std::size_t g0 = 0; g0 < order.size(); g0 += size) {
          const std::size_t count = std::min(size, order.size() - g0);
          std::vector<Alone> mine;
          std::vector<GroupSequence> group(count);
          std::vector<Eigen::VectorXd> first(count, Eigen::VectorXd(model.states));
          for (std::size_t i = 0; i < count; ++i) {
            const RowMatrix& lj = given[order[g0 + i]];
            mine.push_back({lj, RowMatrix(lj.rows(), model.states), Eigen::MatrixXd::Zero(model.states, model.states), {}});
          }
          for (std::size_t i = 0; i < count; ++i) {
            group[i] = GroupSequence::of(mine[i].posteriors);
            group[i].state_posteriors = mine[i].states.data();
            group[i].state_posteriors_stride = model.states;
            group[i].initial = first[i].data();
            group[i].transition_counts = mine[i].counts.data();
          }
          forward_backward(chain, m, std::span<GroupSequence>(group), w);
          for (std::size_t i = 0; i < count; ++i) {
            const Alone& a = alone[order[g0 + i]];
            INFO("group size " << size << ", sequence " << order[g0 + i]);
            REQUIRE(group[i].result.underflow == a.result.underflow);
            if (a.result.underflow) continue;
            CHECK(group[i].result.log_likelihood == a.result.log_likelihood);
            CHECK(mine[i].posteriors == a.posteriors);
            CHECK(mine[i].states == a.states);
            CHECK(mine[i].counts == a.counts);
            CHECK(first[i] == a.states.row(0).transpose());
          }
        }
      }
      // The forward pass alone gives the same log-likelihoods.
      std::vector<RowMatrix> scratch_rows = given;
      std::vector<GroupSequence> group(8);
      for (std::size_t i = 0; i < 8; ++i) {
        group[i] = GroupSequence::of(scratch_rows[i]);
      }
      forward_log_likelihood(chain, m, std::span<GroupSequence>(group), w);
      for (std::size_t i = 0; i < 8; ++i) {
        CHECK(group[i].result.underflow == alone[i].result.underflow);
        if (!alone[i].result.underflow) CHECK(group[i].result.log_likelihood == alone[i].result.log_likelihood);
      }
    }
  }
}

TEST_CASE("a slice of a sequence set is its sequences, and scores and decodes as they do in the whole", "[hmm][sequences]") {
  std::mt19937_64 rng(29);
  const GmmHmm model = test::random_model(3, 2, 2, CovarianceType::full, rng, 1.0);
  std::vector<Eigen::Index> lengths = {5, 17, 1, 40, 9, 23};
  RowMatrix frames(std::accumulate(lengths.begin(), lengths.end(), Eigen::Index(0)), 2);
  std::normal_distribution<double> normal;
  for (Eigen::Index i = 0; i < frames.size(); ++i) frames.data()[i] = normal(rng);
  const SequenceSet all(frames, lengths);
  const auto whole_scores = score(model, all, 1);
  const auto whole_paths = decode(model, all, 1);
  for (const auto& [first, last] : std::vector<std::pair<Eigen::Index, Eigen::Index>>{{0, 6}, {0, 1}, {2, 5}, {5, 6}, {1, 4}}) {
    const SequenceSet part = all.slice(first, last);
    REQUIRE(part.size() == last - first);
    const auto scores = score(model, part, 1);
    const auto paths = decode(model, part, 1);
    for (Eigen::Index s = first; s < last; ++s) {
      const Eigen::Index k = s - first;
      REQUIRE(part.length(k) == all.length(s));
      CHECK(RowMatrix(part.sequence(k)) == RowMatrix(all.sequence(s)));
      CHECK(scores[std::size_t(k)] == whole_scores[std::size_t(s)]);
      CHECK(paths[std::size_t(k)].states == whole_paths[std::size_t(s)].states);
      CHECK(paths[std::size_t(k)].log_probability == whole_paths[std::size_t(s)].log_probability);
    }
  }
  CHECK_THROWS_WITH(all.slice(3, 3), Catch::Contains("sequences [3, 3) of 6"));
  CHECK_THROWS_WITH(all.slice(-1, 2), Catch::Contains("of 6"));
  CHECK_THROWS_WITH(all.slice(4, 7), Catch::Contains("of 6"));
}

TEST_CASE("Viterbi in lock-step groups finds bit for bit each sequence's path alone, whatever the company", "[hmm][viterbi]") {
  std::mt19937_64 rng(15);
  for (int m : {1, 3}) {
    for (Topology topology : {Topology::ergodic, Topology::left_to_right}) {
      for (int n : {5, 24}) {
        INFO("M = " << m << ", N = " << n << ", topology " << int(topology));
        const GmmHmm model = test::random_model(n, m, 3, CovarianceType::full, rng, 1.5, topology);
        const Chain chain = make_chain(model);
        Emissions emissions(model);
        test::Scratch w;
        const std::vector<Eigen::Index> lengths = {37, 1, 12, 37, 5, 64, 2, 19, 3, 11};
        std::vector<RowMatrix> given;
        for (Eigen::Index length : lengths) {
          RowMatrix lj(length, model.components());
          emissions.log_joint(hmm::sample(model, length, rng).frames, lj, w);
          // Rounded log-joints: ties between paths, which must go the same way in any group.
          if (length == 12) lj = lj.array().round().matrix();
          given.push_back(lj);
        }
        given[8].row(1).setConstant(-kInf);  // no path: every δ −inf
        std::vector<ViterbiPath> alone;
        for (const RowMatrix& lj : given) alone.push_back(viterbi(chain, m, lj));
        for (std::size_t size : {std::size_t(1), std::size_t(2), std::size_t(5), std::size_t(8), given.size()}) {
          std::vector<std::size_t> order(given.size());
          std::iota(order.begin(), order.end(), std::size_t(0));
          std::shuffle(order.begin(), order.end(), rng);
          for (std::size_t g0 = 0; g0 < order.size(); g0 += size) {
            std::vector<RowMatrix> group;
            for (std::size_t i = g0; i < std::min(order.size(), g0 + size); ++i) group.push_back(given[order[i]]);
            const std::vector<ViterbiPath> paths = viterbi_group(chain, m, group);
            REQUIRE(paths.size() == group.size());
            for (std::size_t i = 0; i < group.size(); ++i) {
              const ViterbiPath& a = alone[order[g0 + i]];
              INFO("group size " << size << ", sequence " << order[g0 + i]);
              CHECK(paths[i].states == a.states);
              CHECK(paths[i].components == a.components);
              CHECK(paths[i].log_probability == a.log_probability);  // −inf for the sequence with no path
            }
          }
        }
      }
    }
  }
}
