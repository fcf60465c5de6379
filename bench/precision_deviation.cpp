// How far single-precision densities move Baum-Welch from the double path:
// for the Table II sizes (240 × 180 frames), train from the same k-means
// start for a number of iterations in each precision and print, per
// iteration, both log-likelihoods and their relative difference, and at the
// end the largest differences of the parameters. Then each precision trained
// to convergence (tolerance 1e-6, at most 100 iterations): double, single, and
// mixed (single, finishing in double), with their iterations, seconds, final
// log-likelihoods and the parameters' distance from the double model. JSON on
// standard output.
//   precision_deviation [iterations]
#include "training_setup.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>

using namespace avmap;

namespace {
hmm::TrainingReport run(hmm::GmmHmm& model, const hmm::SequenceSet& data, int iterations, kernels::Precision precision,
                        double tolerance = 0.0, bool finish_in_double = false) {
  hmm::TrainingOptions options;
  options.max_iterations = iterations;
  options.tolerance = tolerance;
  options.threads = 2;
  options.precision = precision;
  options.finish_in_double = finish_in_double;
  return hmm::train(model, data, options);
}

// max over k of ‖a_k − b_k‖_max / ‖b_k‖_max (covariances), and of the means in units of each
// component's largest standard deviation.
std::pair<double, double> parameter_deviation(const hmm::GmmHmm& single, const hmm::GmmHmm& exact) {
  double means = 0.0, covariances = 0.0;
  for (int k = 0; k < exact.components(); ++k) {
    const Eigen::MatrixXd& u = exact.covariances[std::size_t(k)];
    const double spread = std::sqrt(u.diagonal().maxCoeff());
    means = std::max(means, (single.means.col(k) - exact.means.col(k)).cwiseAbs().maxCoeff() / spread);
    covariances = std::max(covariances, (single.covariances[std::size_t(k)] - u).cwiseAbs().maxCoeff() / u.cwiseAbs().maxCoeff());
  }
  return {means, covariances};
}
}  // namespace

int main(int argc, char** argv) {
  const int iterations = argc > 1 ? std::atoi(argv[1]) : 10;
  nlohmann::json out = nlohmann::json::array();
  for (auto [d, n, m] : {std::tuple{14, 48, 8}, {40, 48, 8}, {154, 48, 1}}) {
    const bench::TrainingSetup& s = bench::training_setup(240, 180, d, n, m);
    hmm::GmmHmm exact = s.start, single = s.start;
    const hmm::TrainingReport a = run(exact, s.data, iterations, kernels::Precision::double_precision);
    const hmm::TrainingReport b = run(single, s.data, iterations, kernels::Precision::single_precision);
    nlohmann::json rows = nlohmann::json::array();
    double worst = 0.0;
    for (std::size_t i = 0; i < std::min(a.iterations.size(), b.iterations.size()); ++i) {
      const double la = a.iterations[i].log_likelihood, lb = b.iterations[i].log_likelihood;
      const double relative = std::abs(lb - la) / std::abs(la);
      worst = std::max(worst, relative);
      rows.push_back({{"iteration", i + 1}, {"double", la}, {"single", lb}, {"relative", relative}});
    }
    const auto [means, covariances] = parameter_deviation(single, exact);
    // To convergence in each precision.
    constexpr double kTolerance = 1e-6;
    constexpr int kCap = 100;
    hmm::GmmHmm converged_double = s.start;
    const hmm::TrainingReport reference = run(converged_double, s.data, kCap, kernels::Precision::double_precision, kTolerance);
    nlohmann::json converged = nlohmann::json::array();
    for (const char* mode : {"double", "single", "mixed"}) {
      hmm::GmmHmm model = s.start;
      const bool is_double = std::string(mode) == "double";
      const hmm::TrainingReport r =
          is_double ? reference
                    : run(model, s.data, kCap, kernels::Precision::single_precision, kTolerance, std::string(mode) == "mixed");
      if (is_double) model = converged_double;
      int singles = 0;
      for (const hmm::IterationRecord& record : r.iterations) singles += record.precision == kernels::Precision::single_precision;
      const auto [mean_distance, covariance_distance] = parameter_deviation(model, converged_double);
      const double l = r.iterations.back().log_likelihood, l_double = reference.iterations.back().log_likelihood;
      converged.push_back({{"mode", mode}, {"iterations", r.iterations.size()}, {"single_iterations", singles},
                           {"converged", r.converged}, {"decreases", r.decreases}, {"seconds", r.seconds},
                           {"log_likelihood", l}, {"relative_to_double", (l - l_double) / std::abs(l_double)},
                           {"mean_deviation_in_sd", mean_distance}, {"relative_covariance_deviation", covariance_distance}});
      std::fprintf(stderr, "  %s: %zu iterations (%d single), converged %d, %.2f s, L %.10e (%.2e relative to double)\n", mode,
                   r.iterations.size(), singles, int(r.converged), r.seconds, l, (l - l_double) / std::abs(l_double));
    }
    out.push_back({{"d", d}, {"N", n}, {"M", m}, {"density", std::string(hmm::to_string(a.iterations.back().density))},
                   {"iterations", rows}, {"max_relative_log_likelihood", worst},
                   {"max_mean_deviation_in_sd", means}, {"max_relative_covariance_deviation", covariances},
                   {"tolerance", kTolerance}, {"cap", kCap}, {"converged", converged}});
    std::fprintf(stderr, "d=%d N=%d M=%d: max relative log-likelihood difference %.3g; means %.3g sd; covariances %.3g\n", d, n, m,
                 worst, means, covariances);
  }
  std::printf("%s\n", out.dump(1).c_str());
  return 0;
}
