// Helpers shared by the tests: random models and data.
#pragma once

#include "skip.hpp"

#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sample.hpp"
#include "avmap/hmm/sequences.hpp"

#include <Eigen/Dense>

#include <atomic>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

namespace avmap::test {

// The scratch a test hands to whichever kernel it calls (each algorithm names its own buffers).
struct Scratch {
  hmm::EmissionScratch emissions;
  hmm::ForwardBackwardScratch forward_backward;
  operator hmm::EmissionScratch&() { return emissions; }
  operator hmm::ForwardBackwardScratch&() { return forward_backward; }
  operator kernels::GaussianScratch&() { return emissions.gaussian; }
};


// ctest runs every TEST_CASE as its own process, several at once: the
// folder carries the process id so that two cases asking for the same name
// never write each other's files, and it is removed when the process ends.
inline std::filesystem::path temp_dir(const std::string& name) {
  struct Folders {
    std::vector<std::filesystem::path> made;
    ~Folders() {
      std::error_code ignored;
      for (const auto& dir : made) std::filesystem::remove_all(dir, ignored);
    }
  };
  static Folders folders;
  const auto dir = std::filesystem::path(AVMAP_TEST_TMPDIR) / (name + "." + std::to_string(::getpid()));
  if (std::filesystem::create_directories(dir)) folders.made.push_back(dir);
  return dir;
}

// A random SPD matrix with eigenvalues roughly in [floor, floor + scale·d].
inline Eigen::MatrixXd random_spd(int d, std::mt19937_64& rng, double scale = 0.5, double floor = 0.2) {
  std::normal_distribution<double> normal;
  Eigen::MatrixXd b(d, d);
  for (int r = 0; r < d; ++r)
    for (int c = 0; c < d; ++c) b(r, c) = scale * normal(rng);
  return b * b.transpose() + floor * Eigen::MatrixXd::Identity(d, d);
}

// A random model: means spread by `separation`, random SPD covariances,
// random stochastic π, A (with self-transition bias) and c.
inline hmm::GmmHmm random_model(int n, int m, int d, hmm::CovarianceType type, std::mt19937_64& rng,
                                double separation = 3.0, hmm::Topology topology = hmm::Topology::ergodic) {
  hmm::GmmHmm model = hmm::make_model(n, m, d, type, topology);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.2, 1.0);
  if (topology == hmm::Topology::ergodic) {
    Eigen::VectorXd pi(n);
    for (int j = 0; j < n; ++j) pi(j) = uniform(rng);
    model.log_initial = (pi / pi.sum()).array().log();
    for (int i = 0; i < n; ++i) {
      Eigen::RowVectorXd row(n);
      for (int j = 0; j < n; ++j) row(j) = uniform(rng) + (i == j ? 2.0 : 0.0);
      model.log_transition.row(i) = (row / row.sum()).array().log();
    }
  }
  for (int j = 0; j < n; ++j) {
    Eigen::RowVectorXd w(m);
    for (int c = 0; c < m; ++c) w(c) = uniform(rng);
    model.log_weights.row(j) = (w / w.sum()).array().log();
  }
  for (int k = 0; k < n * m; ++k) {
    for (int i = 0; i < d; ++i) model.means(i, k) = separation * normal(rng);
    if (type == hmm::CovarianceType::full)
      model.covariances[std::size_t(k)] = random_spd(d, rng);
    else
      for (int i = 0; i < d; ++i) model.variances(i, k) = uniform(rng);
  }
  return model;
}

inline hmm::SequenceSet sample_set(const hmm::GmmHmm& model, int sequences, int length, std::mt19937_64& rng,
                                   std::vector<int>* states = nullptr) {
  RowMatrix frames(Eigen::Index(sequences) * length, model.dim);
  for (int s = 0; s < sequences; ++s) {
    const auto seq = hmm::sample(model, length, rng);
    frames.middleRows(Eigen::Index(s) * length, length) = seq.frames;
    if (states) states->insert(states->end(), seq.states.begin(), seq.states.end());
  }
  return hmm::SequenceSet(std::move(frames), std::vector<Eigen::Index>(std::size_t(sequences), length));
}

}  // namespace avmap::test
