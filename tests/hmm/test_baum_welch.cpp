// Baum-Welch: monotone likelihood, recovery of known parameters, thread-count
// independence, robustness to singular data, and its alternative kernels.
#include "avmap/hmm/baum_welch.hpp"

#include "avmap/hmm/density_bound.hpp"
#include "avmap/hmm/initialize.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <barrier>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <numeric>
#include <thread>

using namespace avmap;
using namespace avmap::hmm;

namespace {
bool identical(const GmmHmm& a, const GmmHmm& b) {
  if (a.states != b.states || a.mixtures != b.mixtures || a.dim != b.dim) return false;
  if (a.log_initial != b.log_initial || a.log_transition != b.log_transition || a.log_weights != b.log_weights ||
      a.means != b.means || a.variances != b.variances || a.covariances.size() != b.covariances.size())
    return false;
  for (std::size_t k = 0; k < a.covariances.size(); ++k)
    if (a.covariances[k] != b.covariances[k]) return false;
  return true;
}

bool all_finite(const GmmHmm& m) {
  bool ok = !m.log_initial.array().isNaN().any() && !m.log_transition.array().isNaN().any() &&
            !m.log_weights.array().isNaN().any() && m.means.allFinite();
  for (const auto& u : m.covariances) ok = ok && u.allFinite();
  return ok && (m.variances.size() == 0 || m.variances.allFinite());
}

TrainingOptions plain_em(int iterations) {
  TrainingOptions o;
  o.max_iterations = iterations;
  o.tolerance = 0.0;
  o.regularization = {0.0, 0.0};  // exact EM: no floor, no prior
  return o;
}
}  // namespace

TEST_CASE("Baum-Welch never decreases the log-likelihood", "[hmm][baum_welch]") {
  std::mt19937_64 rng(21);
  for (auto type : {CovarianceType::full, CovarianceType::diagonal}) {
    for (auto topology : {Topology::ergodic, Topology::left_to_right}) {
      INFO(to_string(type) << " " << to_string(topology));
      const GmmHmm truth = test::random_model(3, 2, 3, type, rng, 2.0, topology);
      const SequenceSet data = test::sample_set(truth, 30, 80, rng);
      GmmHmm model = initialize_model(data, 4, 2, type, topology, {.seed = 1});
      const TrainingReport report = train(model, data, plain_em(25));
      REQUIRE(report.iterations.size() == 25);
      for (std::size_t i = 1; i < report.iterations.size(); ++i) {
        const double prev = report.iterations[i - 1].log_likelihood;
        CHECK(report.iterations[i].log_likelihood >= prev - 1e-9 * std::abs(prev));
      }
      CHECK(all_finite(model));
    }
  }
}

TEST_CASE("Baum-Welch recovers the parameters of the HMM that generated the data", "[hmm][baum_welch]") {
  std::mt19937_64 rng(22);
  GmmHmm truth = make_model(3, 1, 2, CovarianceType::full, Topology::ergodic);
  truth.means << 0.0, 4.0, -4.0, 0.0, 4.0, 4.0;
  truth.covariances[0] << 1.0, 0.3, 0.3, 0.5;
  truth.covariances[1] << 0.6, -0.2, -0.2, 1.2;
  truth.covariances[2] << 0.8, 0.0, 0.0, 0.8;
  Eigen::Matrix3d a;
  a << 0.8, 0.15, 0.05, 0.1, 0.7, 0.2, 0.25, 0.05, 0.7;
  truth.log_transition = a.array().log();
  const SequenceSet data = test::sample_set(truth, 200, 100, rng);
  GmmHmm model = initialize_model(data, 3, 1, CovarianceType::full, Topology::ergodic, {.seed = 3});
  TrainingOptions options;
  options.tolerance = 1e-6;
  const TrainingReport report = train(model, data, options);
  CHECK(report.converged);
  // Match learned states to true ones by nearest mean.
  std::vector<int> match(3);
  for (int j = 0; j < 3; ++j) {
    Eigen::Index best;
    (model.means.colwise() - truth.means.col(j)).colwise().squaredNorm().minCoeff(&best);
    match[std::size_t(j)] = int(best);
  }
  std::vector<int> sorted = match;
  std::sort(sorted.begin(), sorted.end());
  REQUIRE(sorted == std::vector<int>{0, 1, 2});
  for (int j = 0; j < 3; ++j) {
    const int l = match[std::size_t(j)];
    CHECK((model.means.col(l) - truth.means.col(j)).norm() < 0.05);
    CHECK((model.covariances[std::size_t(l)] - truth.covariances[std::size_t(j)]).norm() < 0.06);
    for (int i = 0; i < 3; ++i)
      CHECK(std::exp(model.log_transition(l, match[std::size_t(i)])) == Approx(a(j, i)).margin(0.02));
  }
}

TEST_CASE("the trained model is bit-identical for 1 and 2 threads", "[hmm][baum_welch]") {
  std::mt19937_64 rng(23);
  const GmmHmm truth = test::random_model(4, 2, 5, CovarianceType::full, rng, 1.5);
  const SequenceSet data = test::sample_set(truth, 37, 61, rng);  // several frame blocks and sequences
  for (auto type : {CovarianceType::full, CovarianceType::diagonal}) {
    const GmmHmm start = initialize_model(data, 6, 2, type, Topology::ergodic, {.seed = 9});
    GmmHmm one = start, two = start;
    TrainingOptions options = plain_em(8);
    options.threads = 1;
    const auto r1 = train(one, data, options);
    options.threads = 2;
    const auto r2 = train(two, data, options);
    CHECK(identical(one, two));
    for (std::size_t i = 0; i < r1.iterations.size(); ++i)
      CHECK(r1.iterations[i].log_likelihood == r2.iterations[i].log_likelihood);
  }
}

TEST_CASE("an E-step in waves of statistics blocks trains the model one wave does, for any thread count", "[hmm][baum_welch][blocks]") {
  // 11 blocks of ≥ 8192 frames and a budget of one byte: 1 thread runs 6 waves of ≤ 2 blocks, 3 threads 2 waves of
  // ≤ 6, 8 threads one wave; the default budget, one wave.
  std::mt19937_64 rng(24);
  const GmmHmm truth = test::random_model(3, 1, 2, CovarianceType::full, rng, 1.5);
  const SequenceSet data = test::sample_set(truth, 360, 250, rng);
  REQUIRE(statistics_blocks(data).size() - 1 == 11);
  const GmmHmm start = initialize_model(data, 3, 1, CovarianceType::full, Topology::ergodic, {.seed = 2});
  std::vector<GmmHmm> trained;
  std::vector<double> last;
  for (int threads : {1, 3, 8, 0}) {
    GmmHmm m = start;
    TrainingOptions options = plain_em(3);
    options.threads = threads;
    if (threads > 0) options.e_step_bytes = 1;
    last.push_back(train(m, data, options).iterations.back().log_likelihood);
    trained.push_back(m);
  }
  for (std::size_t i = 1; i < trained.size(); ++i) {
    CHECK(identical(trained[0], trained[i]));
    CHECK(last[0] == last[i]);
  }
}

TEST_CASE("component statistics equal the weighted means and covariances of the kept frames, in both forms", "[hmm][baum_welch][statistics]") {
  // d ≤ 24 takes the feature form (sums of [1, x', x'x'ᵀ] about the block's
  // mean), d = 30 the exact form (gathers); the far case puts components
  // 1e4 spreads from the block's mean, where the feature form must hand them
  // to the exact form (a raw-moment difference would lose ~8 digits).
  std::mt19937_64 rng(17);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  // K = 7: one short run of the feature form's 8-component runs; K = 20: two whole runs and a short one.
  for (int d : {3, 14, 30}) {
    for (auto [k, far] : {std::pair{7, false}, {7, true}, {20, false}}) {
      INFO("d = " << d << ", K = " << k << (far ? ", far components" : ""));
      const std::vector<Eigen::Index> lengths{130, 400, 77, 290};
      const Eigen::Index t_total = std::accumulate(lengths.begin(), lengths.end(), Eigen::Index(0));
      RowMatrix frames(t_total, d), posteriors(t_total, k);
      for (Eigen::Index t = 0; t < t_total; ++t) {
        // Frames in two clusters; in the far case the second sits 1e4 away.
        const bool second = t % 3 == 0;
        for (int i = 0; i < d; ++i) frames(t, i) = normal(rng) + (second ? (far ? 1e4 : 2.0) : 0.0);
        double total = 0.0;
        for (int j = 0; j < k; ++j) {
          // Components 0–2 belong to the second cluster; some posteriors fall below the threshold
          // (in the far case all those of the other cluster: each component's kept frames are tight).
          const bool mine = (j < 3) == second;
          const double p = mine ? uniform(rng) : (far || uniform(rng) < 0.5 ? 1e-14 : 1e-3 * uniform(rng));
          posteriors(t, j) = p;
          total += p;
        }
        posteriors.row(t) /= total;
      }
      const SequenceSet data(frames, lengths);
      const double threshold = 1e-10;
      const ComponentStatistics got = component_statistics(data, posteriors, CovarianceType::full, threshold, 2);
      Eigen::Index kept_pairs = 0;
      for (int j = 0; j < k; ++j) {
        double occupancy = 0.0, mass = 0.0;
        Eigen::VectorXd sum = Eigen::VectorXd::Zero(d);
        for (Eigen::Index t = 0; t < t_total; ++t) {
          const double g = posteriors(t, j);
          occupancy += g;
          if (g > threshold) {
            mass += g;
            sum += g * frames.row(t).transpose();
            ++kept_pairs;
          }
        }
        const Eigen::VectorXd mean = sum / mass;
        Eigen::MatrixXd covariance = Eigen::MatrixXd::Zero(d, d);
        for (Eigen::Index t = 0; t < t_total; ++t)
          if (posteriors(t, j) > threshold) {
            const Eigen::VectorXd z = frames.row(t).transpose() - mean;
            covariance += posteriors(t, j) * z * z.transpose();
          }
        covariance /= mass;
        CHECK(got.occupancy(j) == Approx(occupancy).epsilon(1e-13));
        CHECK((got.means.col(j) - mean).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + mean.cwiseAbs().maxCoeff()));
        CHECK((got.covariances[std::size_t(j)] - covariance).cwiseAbs().maxCoeff() <= 1e-12 * covariance.cwiseAbs().maxCoeff());
      }
      CHECK(got.kept_pairs == kept_pairs);
    }
  }
}

TEST_CASE("duplicated and constant dimensions train without NaN", "[hmm][baum_welch]") {
  std::mt19937_64 rng(24);
  const GmmHmm truth = test::random_model(3, 1, 2, CovarianceType::full, rng, 3.0);
  const SequenceSet base = test::sample_set(truth, 20, 50, rng);
  RowMatrix frames(base.total_frames(), 4);
  frames.leftCols(2) = base.frames();
  frames.col(2) = base.frames().col(0);  // duplicated dimension
  frames.col(3).setConstant(7.0);        // constant dimension
  const SequenceSet data(frames, base.lengths());
  for (auto type : {CovarianceType::full, CovarianceType::diagonal}) {
    GmmHmm model = initialize_model(data, 3, 2, type, Topology::ergodic, {.seed = 2});
    bool repaired = false;
    const auto report = train(model, data, plain_em(10), [&](const IterationRecord& r) {
      for (const auto& e : r.events) repaired = repaired || e.find("singular") != std::string::npos ||
                                                e.find("raised") != std::string::npos;
    });
    CHECK(all_finite(model));
    for (const auto& r : report.iterations) CHECK(std::isfinite(r.log_likelihood));
    CHECK(repaired);  // the training log says what was repaired
  }
}

TEST_CASE("NaN input is rejected with a clear error", "[hmm][baum_welch]") {
  RowMatrix frames = RowMatrix::Ones(10, 2);
  frames(7, 1) = std::nan("");
  try {
    SequenceSet bad(frames, {4, 6}, "train");
    FAIL("no error");
  } catch (const avmap::Error& e) {
    CHECK(std::string(e.what()) == "train: sequence 1, frame 3, dimension 1 is nan");
  }
  CHECK_THROWS_AS(SequenceSet(RowMatrix::Ones(10, 2), {4, 5}), avmap::Error);
  CHECK_THROWS_AS(SequenceSet(RowMatrix::Ones(10, 2), {10, 0}), avmap::Error);
  GmmHmm model = make_model(2, 1, 3, CovarianceType::full, Topology::ergodic);
  CHECK_THROWS_AS(train(model, SequenceSet(RowMatrix::Ones(10, 2), {10})), avmap::Error);
}

TEST_CASE("posterior-sparse statistics and the natural form keep the likelihood trajectory", "[hmm][baum_welch]") {
  std::mt19937_64 rng(25);
  const GmmHmm truth = test::random_model(5, 2, 6, CovarianceType::full, rng, 2.5);
  SequenceSet data = test::sample_set(truth, 25, 120, rng);
  const GmmHmm start = initialize_model(data, 5, 2, CovarianceType::full, Topology::ergodic, {.seed = 4});
  auto run = [&](DensityForm form, double threshold) {
    GmmHmm m = start;
    TrainingOptions o = plain_em(12);
    o.density = form;
    o.posterior_threshold = threshold;
    return std::make_pair(train(m, data, o), m);
  };
  const auto [dense, dense_model] = run(DensityForm::cholesky, 0.0);
  const auto [sparse, sparse_model] = run(DensityForm::cholesky, 1e-10);
  const auto [natural, natural_model] = run(DensityForm::natural, 1e-10);
  CHECK(sparse.iterations.back().statistics_fraction < 0.9);
  for (std::size_t i = 0; i < dense.iterations.size(); ++i) {
    const double l = dense.iterations[i].log_likelihood;
    CHECK(std::abs(sparse.iterations[i].log_likelihood - l) <= 1e-9 * std::abs(l));
    CHECK(std::abs(natural.iterations[i].log_likelihood - l) <= 1e-9 * std::abs(l));
    CHECK(natural.iterations[i].density == DensityForm::natural);
  }
  CHECK((natural_model.means - dense_model.means).cwiseAbs().maxCoeff() < 1e-6);
}

TEST_CASE("empty components are re-seeded and empty states kept, and both are reported", "[hmm][baum_welch]") {
  std::mt19937_64 rng(26);
  const GmmHmm truth = test::random_model(2, 1, 2, CovarianceType::full, rng, 3.0);
  const SequenceSet data = test::sample_set(truth, 10, 60, rng);
  GmmHmm model = initialize_model(data, 3, 2, CovarianceType::full, Topology::ergodic, {.seed = 5});
  model.means.col(1).setConstant(1e4);  // state 0, mixture 1: far from all data
  model.means.col(4).setConstant(-1e4);  // state 2: far from all data
  model.means.col(5).setConstant(-1e4);
  std::vector<std::string> events;
  train(model, data, plain_em(3), [&](const IterationRecord& r) { events.insert(events.end(), r.events.begin(), r.events.end()); });
  const auto mentions = [&](const std::string& s) {
    return std::any_of(events.begin(), events.end(), [&](const std::string& e) { return e.find(s) != std::string::npos; });
  };
  CHECK(mentions("state 0, mixture 1: occupancy"));
  CHECK(mentions("re-seeded"));
  CHECK(mentions("state 2: occupancy"));
  CHECK(all_finite(model));
  CHECK(model.means(0, 1) < 1e3);  // moved next to its sibling
}

TEST_CASE("score, decode and posteriors agree with each other", "[hmm][baum_welch]") {
  std::mt19937_64 rng(27);
  const GmmHmm model = test::random_model(4, 2, 3, CovarianceType::full, rng, 2.0);
  const SequenceSet data = test::sample_set(model, 9, 70, rng);
  const auto scores = score(model, data, 2);
  const auto post = posteriors(model, data, 2);
  const auto paths = decode(model, data, 2);
  REQUIRE(scores.size() == 9);
  for (std::size_t s = 0; s < 9; ++s) {
    CHECK(scores[s] == Approx(post.log_likelihoods[s]).epsilon(1e-12));
    CHECK(paths[s].log_probability <= scores[s]);
    CHECK(paths[s].states.size() == 70);
  }
  CHECK((post.components.rowwise().sum().array() - 1.0).abs().maxCoeff() < 1e-12);
}

TEST_CASE("a log-likelihood decrease is an event of its iteration, counted, and never convergence", "[hmm][baum_welch]") {
  std::mt19937_64 rng(31);
  const GmmHmm truth = test::random_model(3, 1, 2, CovarianceType::full, rng, 3.0);
  const SequenceSet data = test::sample_set(truth, 10, 60, rng);
  GmmHmm model = initialize_model(data, 3, 1, CovarianceType::full, Topology::ergodic, {.seed = 2});
  TrainingOptions o;
  o.max_iterations = 20;
  o.tolerance = 10.0;  // any increase would count as converged at once
  // After the first iteration, the means are pushed away from the data behind Baum-Welch's back:
  // the second iteration's log-likelihood falls.
  const TrainingReport report = train(model, data, o, [&](const IterationRecord& r) {
    if (r.iteration == 1) model.means.array() += 4.0;
  });
  REQUIRE(report.iterations.size() >= 3);
  const IterationRecord& second = report.iterations[1];
  CHECK(second.decreased);
  CHECK(second.relative_change < 0.0);
  CHECK(std::any_of(second.events.begin(), second.events.end(), [](const std::string& e) { return e.find("log-likelihood decreased") != std::string::npos; }));
  CHECK(report.decreases == 1);
  CHECK(report.converged);  // at the third iteration, which increased again
  CHECK(report.iterations.size() == 3);
  CHECK_FALSE(report.iterations[2].decreased);
}

TEST_CASE("training sizes are checked against the data and floors must be finite and non-negative (D6, D11)", "[hmm][baum_welch]") {
  std::mt19937_64 rng(32);
  const GmmHmm truth = test::random_model(2, 1, 2, CovarianceType::full, rng);
  const SequenceSet data = test::sample_set(truth, 2, 100, rng);  // 200 frames
  CHECK_THROWS_WITH(initialize_model(data, 201, 1, CovarianceType::full, Topology::ergodic),
                    Catch::Contains("N = 201 states × M = 1 mixtures is more components than the 200 training frames") &&
                        Catch::Contains("N·M ≤ 200"));
  CHECK_THROWS_WITH(initialize_model(data, 1000000000, 1, CovarianceType::full, Topology::ergodic), Catch::Contains("N·M ≤ 200"));
  CHECK_THROWS_WITH(initialize_model(data, 20, 1000000, CovarianceType::full, Topology::ergodic), Catch::Contains("N·M ≤ 200"));
  CHECK_THROWS_WITH(initialize_model(data, 65536, 65536, CovarianceType::full, Topology::ergodic), Catch::Contains("N·M ≤ 200"));
  const SequenceSet two(RowMatrix::Random(2, 2), {2});
  CHECK_THROWS_WITH(initialize_model(two, 50, 1, CovarianceType::full, Topology::ergodic), Catch::Contains("the 2 training frames"));
  CHECK_NOTHROW(initialize_model(data, 200, 1, CovarianceType::diagonal, Topology::ergodic));
  for (auto [floor, prior] : {std::pair{-1.0, 0.0}, std::pair{std::nan(""), 0.0}, std::pair{1e-3, -1.0}, std::pair{1e-3, double(INFINITY)}}) {
    InitializationOptions init;
    init.regularization = {floor, prior};
    CHECK_THROWS_WITH(initialize_model(data, 2, 1, CovarianceType::full, Topology::ergodic, init), Catch::Contains("must be finite and ≥ 0"));
    GmmHmm model = truth;
    TrainingOptions o;
    o.regularization = {floor, prior};
    CHECK_THROWS_WITH(train(model, data, o), Catch::Contains("train: the") && Catch::Contains("must be finite and ≥ 0"));
  }
}

TEST_CASE("wrongly sized outputs are refused in release builds too", "[hmm][emissions]") {
  std::mt19937_64 rng(33);
  const GmmHmm model = test::random_model(2, 2, 3, CovarianceType::full, rng);
  const Emissions e(model);
  test::Scratch w;
  const RowMatrix frames = RowMatrix::Random(7, 3);
  RowMatrix out(7, 4);
  CHECK_NOTHROW(e.log_joint(frames, out, w));
  RowMatrix small(6, 4), narrow(7, 3);
  CHECK_THROWS_WITH(e.log_joint(frames, small, w), Catch::Contains("the output is 6×4, expected 7×4"));
  CHECK_THROWS_WITH(e.log_densities(frames, narrow, w), Catch::Contains("the output is 7×3, expected 7×4"));
}

TEST_CASE("the density form is chosen per component: badly scaled components take the Cholesky form", "[hmm][emissions]") {
  std::mt19937_64 rng(5);
  GmmHmm model = test::random_model(8, 4, 6, CovarianceType::full, rng);  // K = 32 ≥ kNaturalFormMinComponents
  REQUIRE(Emissions(model).form() == DensityForm::natural);
  // Three components nearly collapsed (variances ~1e-9 of the others'): their precisions are far from unit scale.
  for (int k : {3, 17, 30}) model.covariances[std::size_t(k)] *= 1e-9;
  const Emissions automatic(model), cholesky(model, DensityForm::cholesky), natural(model, DensityForm::natural);
  CHECK(automatic.form() == DensityForm::mixed);
  CHECK(automatic.natural_components() == 29);
  RowMatrix frames(50, 6);
  for (Eigen::Index t = 0; t < frames.rows(); ++t) frames.row(t) = model.means.col(t % 32).transpose() + 0.3 * RowMatrix::Random(1, 6);
  RowMatrix a(50, 32), c(50, 32), n(50, 32);
  test::Scratch w;
  automatic.log_joint(frames, a, w);
  cholesky.log_joint(frames, c, w);
  natural.log_joint(frames, n, w);
  // The mixed form agrees with the Cholesky form in every column (so each component's column is in its
  // place); the natural columns are the natural form's.
  CHECK(((a - c).cwiseAbs().array() <= 1e-9 * (1.0 + c.cwiseAbs().array())).all());
  CHECK(a.col(0).isApprox(n.col(0), 1e-12));
}

namespace {
// P ranks in one process: each rank's thread contributes its blocks, a barrier later every rank reads all of them.
class ThreadExchange {
 public:
  explicit ThreadExchange(int ranks)
      : ranks_(ranks), parts_(std::size_t(ranks)), barrier_(ranks), mailboxes_(std::size_t(ranks) * std::size_t(ranks)) {}
  class Rank final : public BlockExchange {
   public:
    Rank(ThreadExchange& shared, int rank) : shared_(shared), rank_(rank) {}
    int rank() const override { return rank_; }
    int ranks() const override { return shared_.ranks_; }
    std::vector<double> allgather(std::span<const double> mine, const std::vector<std::size_t>& owned) override {
      if (owned.size() != std::size_t(shared_.ranks_)) throw std::logic_error("owned: one entry per rank");  // no Catch macros off the main thread
      shared_.parts_[std::size_t(rank_)].assign(mine.begin(), mine.end());
      shared_.barrier_.arrive_and_wait();
      std::vector<double> all;
      for (const auto& p : shared_.parts_) all.insert(all.end(), p.begin(), p.end());
      shared_.barrier_.arrive_and_wait();  // nobody overwrites a part before everyone has read it
      return all;
    }
    void send(int to, std::span<const double> values) override {
      Mailbox& box = shared_.mailbox(rank_, to);
      std::lock_guard lock(box.mutex);
      box.messages.emplace_back(values.begin(), values.end());
      box.ready.notify_one();
    }
    void receive(int from, std::span<double> into) override {
      Mailbox& box = shared_.mailbox(from, rank_);
      std::unique_lock lock(box.mutex);
      box.ready.wait(lock, [&] { return !box.messages.empty(); });
      if (box.messages.front().size() != into.size()) throw std::logic_error("receive: a message of another size");
      std::copy(box.messages.front().begin(), box.messages.front().end(), into.begin());
      box.messages.pop_front();
    }
    void broadcast(std::span<double> values, int root) override {
      if (rank_ == root) shared_.parts_[std::size_t(root)].assign(values.begin(), values.end());
      shared_.barrier_.arrive_and_wait();
      if (rank_ != root) std::copy(shared_.parts_[std::size_t(root)].begin(), shared_.parts_[std::size_t(root)].end(), values.begin());
      shared_.barrier_.arrive_and_wait();
    }
   private:
    ThreadExchange& shared_;
    int rank_;
  };
 private:
  struct Mailbox {
    std::mutex mutex;
    std::condition_variable ready;
    std::deque<std::vector<double>> messages;
  };
  Mailbox& mailbox(int from, int to) { return mailboxes_[std::size_t(from) * std::size_t(ranks_) + std::size_t(to)]; }
  int ranks_;
  std::vector<std::vector<double>> parts_;
  std::barrier<> barrier_;
  std::vector<Mailbox> mailboxes_;
};
}  // namespace

TEST_CASE("statistics blocks: fixed by the lengths, balanced over ranks by frames", "[hmm][baum_welch][blocks]") {
  const SequenceSet data(RowMatrix::Zero(30000, 1), std::vector<Eigen::Index>(30, 1000));
  const auto bounds = statistics_blocks(data);
  CHECK(bounds == std::vector<Eigen::Index>{0, 9, 18, 27, 30});  // ≥ 8192 frames each, the last 3000
  CHECK(assign_blocks(data, bounds, 1) == std::vector<Eigen::Index>{0, 4});
  CHECK(assign_blocks(data, bounds, 2) == std::vector<Eigen::Index>{0, 2, 4});
  const auto three = assign_blocks(data, bounds, 3);
  CHECK(three.front() == 0);
  CHECK(three.back() == 4);
  CHECK(std::is_sorted(three.begin(), three.end()));
  CHECK(assign_blocks(data, bounds, 6).back() == 4);  // more ranks than blocks: some own none
}

TEST_CASE("a model trained by 1, 2, 3, 4 or 6 ranks (more than its 4 blocks) merging block statistics up the tree is bit-identical to one process's", "[hmm][baum_welch][blocks]") {
  std::mt19937_64 rng(41);
  const GmmHmm truth = test::random_model(3, 2, 3, CovarianceType::full, rng, 2.0);
  const SequenceSet data = test::sample_set(truth, 40, 700, rng);  // 28,000 frames: blocks of 12, 12, 12 and 4 sequences
  REQUIRE(statistics_blocks(data).size() == 5);
  const GmmHmm start = initialize_model(data, 3, 2, CovarianceType::full, Topology::ergodic, {.seed = 3});
  TrainingOptions o;
  o.max_iterations = 6;
  o.tolerance = 0.0;
  o.threads = 1;
  GmmHmm alone = start;
  const TrainingReport reference = train(alone, data, o);
  for (int ranks : {1, 2, 3, 4, 6}) {
    INFO(ranks << " ranks");
    ThreadExchange exchange(ranks);
    std::vector<GmmHmm> models{std::size_t(ranks), start};
    std::vector<TrainingReport> reports{std::size_t(ranks)};
    std::vector<std::thread> threads;
    for (int r = 0; r < ranks; ++r)
      threads.emplace_back([&, r] {
        ThreadExchange::Rank rank(exchange, r);
        TrainingOptions mine = o;
        mine.exchange = &rank;
        reports[std::size_t(r)] = train(models[std::size_t(r)], data, mine);
      });
    for (auto& t : threads) t.join();
    for (int r = 0; r < ranks; ++r) {
      CHECK(identical(models[std::size_t(r)], alone));
      for (std::size_t i = 0; i < reference.iterations.size(); ++i)
        CHECK(reports[std::size_t(r)].iterations[i].log_likelihood == reference.iterations[i].log_likelihood);
    }
  }
}

TEST_CASE("ranks that each hold only their statistics blocks' sequences train the model of the whole set, bit for bit", "[hmm][baum_welch][blocks][shard]") {
  std::mt19937_64 rng(47);
  const GmmHmm truth = test::random_model(3, 2, 3, CovarianceType::full, rng, 2.0);
  const SequenceSet data = test::sample_set(truth, 40, 700, rng);  // 4 blocks
  const GmmHmm start = initialize_model(data, 3, 2, CovarianceType::full, Topology::ergodic, {.seed = 5});
  TrainingOptions o;
  o.max_iterations = 4;
  o.tolerance = 0.0;
  o.threads = 1;
  o.regularization.relative_floor = 0.5;  // floors that bind: the global variance from the ranks' block sums matters
  GmmHmm alone = start;
  const TrainingReport reference = train(alone, data, o);
  TrainingOptions unfloored = o;
  unfloored.regularization.relative_floor = 0.0;
  GmmHmm free = start;
  train(free, data, unfloored);
  REQUIRE_FALSE(identical(free, alone));  // the floors bind
  for (int ranks : {1, 2, 3, 6}) {
    INFO(ranks << " ranks");
    ThreadExchange exchange(ranks);
    std::vector<GmmHmm> models{std::size_t(ranks), start};
    std::vector<TrainingReport> reports{std::size_t(ranks)};
    std::vector<Eigen::Index> held(std::size_t(ranks), 0);
    std::vector<std::thread> threads;
    for (int r = 0; r < ranks; ++r)
      threads.emplace_back([&, r] {
        ThreadExchange::Rank rank(exchange, r);
        TrainingOptions mine = o;
        mine.exchange = &rank;
        const auto [first, last] = shard_sequences(data.lengths(), o.block_frames, r, ranks);
        SequenceShard shard{first < last ? data.slice(first, last) : SequenceSet(), data.lengths(), first};
        held[std::size_t(r)] = shard.held.total_frames();
        reports[std::size_t(r)] = train(models[std::size_t(r)], std::move(shard), mine);
      });
    for (auto& t : threads) t.join();
    Eigen::Index total = 0;
    for (int r = 0; r < ranks; ++r) {
      CHECK(identical(models[std::size_t(r)], alone));
      CHECK(reports[std::size_t(r)].iterations.back().log_likelihood == reference.iterations.back().log_likelihood);
      if (ranks > 1) CHECK(held[std::size_t(r)] < data.total_frames());
      total += held[std::size_t(r)];
    }
    CHECK(total == data.total_frames());
  }
  // A shard that lacks its blocks' sequences is refused, naming both ranges.
  ThreadExchange two(2);
  std::string message;
  std::thread other([&] {
    ThreadExchange::Rank rank(two, 1);
    TrainingOptions mine = o;
    mine.exchange = &rank;
    try {
      GmmHmm m = start;
      train(m, SequenceShard{data.slice(0, 20), data.lengths(), 0}, mine);
    } catch (const Error& e) {
      message = e.what();
    }
  });
  other.join();
  CHECK_THAT(message, Catch::Contains("this process holds sequences [0, 20) of 40, but its statistics blocks 2 to 3 are sequences [24, 40)"));
}

TEST_CASE("the initialisation sample: every sequence of a small set, every k-th of a large one, never under its floor", "[hmm][initialize]") {
  const std::vector<Eigen::Index> lengths(100, 1000);  // 10^5 frames
  CHECK(initialization_sample(lengths, 10, 0).size() == 100);  // 8 MB < 64 MB
  const auto sample = initialization_sample(lengths, 10, 0, 800000);  // 10^4 frames' worth: every 10th
  CHECK(sample == std::vector<Eigen::Index>{0, 10, 20, 30, 40, 50, 60, 70, 80, 90});
  CHECK(initialization_sample(lengths, 10, 30000, 800000).size() >= 30);  // the floor halves k until it holds
  CHECK(initialization_sample(lengths, 10, 0, 1).size() == 1);
}

TEST_CASE("mixed precision trains in single until converged, then in double until converged again", "[hmm][baum_welch][precision]") {
  std::mt19937_64 rng(31);
  const GmmHmm truth = test::random_model(3, 1, 6, CovarianceType::full, rng, 3.0, Topology::ergodic);
  const SequenceSet data = test::sample_set(truth, 40, 100, rng);
  const GmmHmm start = initialize_model(data, 3, 1, CovarianceType::full, Topology::ergodic, {.seed = 2});
  TrainingOptions options;
  options.max_iterations = 3000;
  options.tolerance = 1e-11;
  options.density = DensityForm::natural;
  GmmHmm exact = start, mixed = start;
  const TrainingReport a = train(exact, data, options);
  parse_training_precision("mixed", "test", options);
  REQUIRE(options.finish_in_double);
  REQUIRE(options.precision == kernels::Precision::single_precision);
  const TrainingReport b = train(mixed, data, options);
  INFO("double: " << a.iterations.size() << " iterations, L " << a.iterations.back().log_likelihood << ", change "
                   << a.iterations.back().relative_change << "; mixed: " << b.iterations.size() << ", L "
                   << b.iterations.back().log_likelihood);
  REQUIRE(a.converged);
  REQUIRE(b.converged);
  // Single iterations first, then at least two in double; the switch is reported and not judged.
  std::size_t first_double = b.iterations.size();
  for (std::size_t i = 0; i < b.iterations.size(); ++i)
    if (b.iterations[i].precision == kernels::Precision::double_precision) {
      first_double = i;
      break;
    }
  INFO("iterations " << b.iterations.size() << ", the first in double " << first_double + 1 << "; double alone "
                     << a.iterations.size());
  REQUIRE(first_double >= 1);
  REQUIRE(b.iterations.size() - first_double >= 2);
  for (std::size_t i = first_double; i < b.iterations.size(); ++i)
    CHECK(b.iterations[i].precision == kernels::Precision::double_precision);
  const auto& switched = b.iterations[first_double].events;
  CHECK(std::count_if(switched.begin(), switched.end(), [](const std::string& e) { return e.find("mixes precisions") != std::string::npos; }) == 1);
  // A fall in single precision (its rounding reached the change) ends the single phase; none in double.
  for (std::size_t i = 0; i < b.iterations.size(); ++i)
    CHECK((!b.iterations[i].decreased || i + 1 == first_double));
  // The single iterations' log-likelihoods are not the double ones, but the model it finishes with is the double
  // path's optimum: the final log-likelihoods agree to the tolerance's order.
  const double la = a.iterations.back().log_likelihood, lb = b.iterations.back().log_likelihood;
  CHECK(std::abs(lb - la) <= 1e-6 * std::abs(la));
  CHECK((mixed.means - exact.means).cwiseAbs().maxCoeff() < 1e-3);

  // A cap: single until two iterations are left, those in double.
  options.tolerance = 0.0;
  options.max_iterations = 6;
  GmmHmm capped = start;
  const TrainingReport c = train(capped, data, options);
  REQUIRE(c.iterations.size() == 6);
  for (std::size_t i = 0; i < 6; ++i)
    CHECK(c.iterations[i].precision == (i < 4 ? kernels::Precision::single_precision : kernels::Precision::double_precision));
  // A cap of one or two: double throughout.
  options.max_iterations = 2;
  GmmHmm short_run = start;
  const TrainingReport d = train(short_run, data, options);
  for (const IterationRecord& r : d.iterations) CHECK(r.precision == kernels::Precision::double_precision);

  CHECK_THROWS_WITH(parse_training_precision("half", "fit", options), Catch::Contains("fit: unknown precision 'half' (expected double, single or mixed)"));
  parse_training_precision("double", "fit", options);
  CHECK((options.precision == kernels::Precision::double_precision && !options.finish_in_double));
}

TEST_CASE("the density bound carried from a previous model is never below the exact log-joint", "[hmm][bounded]") {
  std::mt19937_64 rng(41);
  const GmmHmm before = test::random_model(6, 2, 9, CovarianceType::full, rng, 1.5, Topology::ergodic);
  const SequenceSet data = test::sample_set(before, 4, 150, rng);
  const auto factors = [](const GmmHmm& m) {
    std::vector<Eigen::MatrixXd> lower;
    for (const Eigen::MatrixXd& u : m.covariances) lower.emplace_back(Eigen::LLT<Eigen::MatrixXd>(u).matrixL());
    return lower;
  };
  const Eigen::Index t = data.total_frames(), k = before.components();
  RowMatrix joint(t, k), upper(t, k), reference(t, k);
  DistanceMatrix distances(t, k);
  BoundScratch scratch;
  EmissionScratch es;
  // Without a previous model every pair is computed, and the distances recorded.
  const std::vector<Eigen::MatrixXd> lower_before = factors(before);
  const Emissions exact_before(before, lower_before, DensityForm::cholesky);
  const DensityBound first(before, lower_before, Eigen::MatrixXd(), {}, 40.0);
  CHECK_FALSE(first.has_previous());
  CHECK(first.log_joint(exact_before, data.frames(), distances, joint, upper, scratch) == t * k);
  exact_before.log_joint(data.frames(), reference, es);
  CHECK(joint == reference);
  for (double step : {0.0, 0.01, 0.1, 0.5}) {
    // The next model: means moved and covariances stretched by `step`.
    GmmHmm after = before;
    std::normal_distribution<double> normal;
    for (Eigen::Index i = 0; i < after.means.size(); ++i) after.means.data()[i] += step * normal(rng);
    for (auto& u : after.covariances) {
      Eigen::MatrixXd b = Eigen::MatrixXd::Identity(9, 9);
      for (Eigen::Index i = 0; i < b.size(); ++i) b.data()[i] += 0.3 * step * normal(rng);
      u = b * u * b.transpose();
    }
    const std::vector<Eigen::MatrixXd> lower_after = factors(after);
    const Emissions exact_after(after, lower_after, DensityForm::cholesky);
    exact_after.log_joint(data.frames(), reference, es);
    const DensityBound bound(after, lower_after, before.means, lower_before, 10.0);
    REQUIRE(bound.has_previous());
    DistanceMatrix carried = distances;
    const Eigen::Index computed = bound.log_joint(exact_after, data.frames(), carried, joint, upper, scratch);
    Eigen::Index finite = 0;
    for (Eigen::Index r = 0; r < t; ++r) {
      const double best = reference.row(r).maxCoeff();
      for (Eigen::Index c = 0; c < k; ++c) {
        INFO("step " << step << ", frame " << r << ", component " << c << ": exact " << reference(r, c) << ", bound " << upper(r, c));
        CHECK(upper(r, c) >= reference(r, c) - 1e-9 * std::abs(reference(r, c)));
        if (std::isfinite(joint(r, c))) {
          ++finite;
          CHECK(joint(r, c) == Approx(reference(r, c)).epsilon(1e-12));
          CHECK(upper(r, c) == joint(r, c));
        } else {
          CHECK(reference(r, c) < best - 10.0);  // a skipped pair is provably negligible
        }
      }
    }
    CHECK(finite == computed);
    if (step <= 0.01) CHECK(computed < t * k / 2);  // near the previous model the bound excludes most pairs
  }
}

TEST_CASE("bounded densities train within their reported bounds, close to exact, the same for any thread count", "[hmm][bounded]") {
  std::mt19937_64 rng(43);
  const GmmHmm truth = test::random_model(8, 2, 12, CovarianceType::full, rng, 2.0, Topology::ergodic);
  const SequenceSet data = test::sample_set(truth, 30, 120, rng);
  GmmHmm start = initialize_model(data, 8, 2, CovarianceType::full, Topology::ergodic, {.seed = 3});
  TrainingOptions options;
  options.max_iterations = 20;
  options.tolerance = 0.0;
  options.density = DensityForm::cholesky;
  train(start, data, options);  // where the model moves little between iterations, as EM does most of its iterations
  options.max_iterations = 8;
  GmmHmm exact = start, bounded = start, bounded_one = start;
  const TrainingReport a = train(exact, data, options);
  options.bounded_densities = true;
  const TrainingReport b = train(bounded, data, options);
  options.threads = 1;
  const TrainingReport c = train(bounded_one, data, options);
  CHECK(identical(bounded, bounded_one));
  REQUIRE(a.iterations.size() == b.iterations.size());
  for (std::size_t i = 0; i < a.iterations.size(); ++i) {
    const IterationRecord &x = a.iterations[i], &y = b.iterations[i];
    INFO("iteration " << i + 1 << ": exact " << x.log_likelihood << ", bounded " << y.log_likelihood << " ≤ " << y.log_likelihood_bound
                      << ", computed " << y.exact_fraction);
    CHECK(x.exact_fraction == 1.0);
    CHECK(x.log_likelihood_bound == x.log_likelihood);
    CHECK(y.exact_fraction <= (i == 0 ? 1.0 : 0.3));
    CHECK(y.log_likelihood <= y.log_likelihood_bound);
    CHECK(y.log_likelihood_bound - y.log_likelihood <= 1e-9 * std::abs(y.log_likelihood));
    CHECK(std::abs(y.log_likelihood - x.log_likelihood) <= 1e-9 * std::abs(x.log_likelihood));
    CHECK(y.log_likelihood == c.iterations[i].log_likelihood);
  }
  CHECK((bounded.means - exact.means).cwiseAbs().maxCoeff() < 1e-6);
  CHECK(b.iterations.front().exact_fraction == 1.0);  // nothing to carry into the first iteration
  // A changed model drops what was carried: its next iteration computes every pair.
  options.threads = 0;
  GmmHmm again = start;
  BaumWelch trainer(again, data, options);
  trainer.iterate();
  trainer.iterate();
  CHECK(trainer.iterate().exact_fraction < 1.0);
  again = start;
  trainer.model_changed();
  CHECK(trainer.iterate().exact_fraction == 1.0);

  // What it cannot do.
  options.threads = 0;
  options.precision = kernels::Precision::single_precision;
  GmmHmm m = start;
  CHECK_THROWS_WITH(BaumWelch(m, data, options), Catch::Contains("bounded densities are computed in double precision only"));
  options.precision = kernels::Precision::double_precision;
  options.bound_margin = 0.0;
  CHECK_THROWS_WITH(BaumWelch(m, data, options), Catch::Contains("margin must be finite and > 0"));
  options.bound_margin = 40.0;
  GmmHmm diagonal = initialize_model(data, 3, 1, CovarianceType::diagonal, Topology::ergodic, {.seed = 3});
  CHECK_THROWS_WITH(BaumWelch(diagonal, data, options), Catch::Contains("bounded densities need full covariances"));
}
