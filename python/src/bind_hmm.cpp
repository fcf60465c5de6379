// The GMM-HMM engine's bindings: the model, inference, the E-step the
// package's own M-step drives (Trainer, ExpectedStatistics), the chain on
// given log-likelihoods, and model files.
#include "convert.hpp"

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/threads.hpp"
#include "avmap/io/model_file.hpp"

#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <string>
#include <utility>

namespace avmap::python {
namespace {

// A model from hmmlearn-style parameters with M mixtures per state: weights
// N×M, means N×M×d, covars N×M×d×d ("full") or N×M×d ("diag"); the package
// expands "tied" and "spherical" (and passes M = 1 for GaussianHMM).
hmm::GmmHmm make_model(const Array& startprob, const Array& transmat, const Array& weights, const Array& means, const Array& covars,
                       const std::string& covariance) {
  if (means.ndim() != 3) throw py::value_error("means must be 3-dimensional (n_components × n_mix × n_features)");
  const auto n = means.shape(0), mix = means.shape(1), d = means.shape(2);
  require_shape(startprob, {n}, "startprob");
  require_shape(transmat, {n, n}, "transmat");
  require_shape(weights, {n, mix}, "weights");
  const bool full = covariance == "full";
  if (!full && covariance != "diag") throw py::value_error("covariance must be 'full' or 'diag', got '" + covariance + "'");
  if (full) require_shape(covars, {n, mix, d, d}, "covars");
  else require_shape(covars, {n, mix, d}, "covars");
  hmm::GmmHmm m = hmm::make_model(int(n), int(mix), int(d), full ? hmm::CovarianceType::full : hmm::CovarianceType::diagonal,
                                  hmm::Topology::ergodic);
  auto s = startprob.unchecked<1>();
  auto a = transmat.unchecked<2>();
  auto w = weights.unchecked<2>();
  auto mu = means.unchecked<3>();
  for (py::ssize_t i = 0; i < n; ++i) {
    m.log_initial(i) = log_or_minus_infinity(s(i));
    for (py::ssize_t j = 0; j < n; ++j) m.log_transition(i, j) = log_or_minus_infinity(a(i, j));
    for (py::ssize_t c = 0; c < mix; ++c) {
      m.log_weights(i, c) = log_or_minus_infinity(w(i, c));
      for (py::ssize_t k = 0; k < d; ++k) m.means(k, i * mix + c) = mu(i, c, k);
    }
  }
  if (full) {
    auto v = covars.unchecked<4>();
    for (py::ssize_t i = 0; i < n; ++i)
      for (py::ssize_t c = 0; c < mix; ++c)
        for (py::ssize_t r = 0; r < d; ++r)
          for (py::ssize_t q = 0; q < d; ++q) m.covariances[std::size_t(i * mix + c)](r, q) = v(i, c, r, q);
  } else {
    auto v = covars.unchecked<3>();
    for (py::ssize_t i = 0; i < n; ++i)
      for (py::ssize_t c = 0; c < mix; ++c)
        for (py::ssize_t k = 0; k < d; ++k) m.variances(k, i * mix + c) = v(i, c, k);
  }
  return m;
}

// The package's layout of a model's parameters (the inverse of make_model).
py::tuple model_parameters(const hmm::GmmHmm& m) {
  const py::ssize_t n = m.states, mix = m.mixtures, d = m.dim;
  py::array_t<double> start(n), trans({n, n}), weights({n, mix});
  for (py::ssize_t i = 0; i < n; ++i) {
    start.mutable_at(i) = std::exp(m.log_initial(i));
    for (py::ssize_t j = 0; j < n; ++j) trans.mutable_at(i, j) = std::exp(m.log_transition(i, j));
    for (py::ssize_t c = 0; c < mix; ++c) weights.mutable_at(i, c) = std::exp(m.log_weights(i, c));
  }
  return py::make_tuple(start, trans, weights, component_means(m.means, n, mix),
                        component_covariances(m.covariance == hmm::CovarianceType::full, m.covariances, m.variances, n, mix, d),
                        m.covariance == hmm::CovarianceType::full ? "full" : "diag");
}

// The Markov chain of startprob (N) and transmat (N×N).
hmm::Chain make_chain(const Array& startprob, const Array& transmat) {
  if (startprob.ndim() != 1) throw py::value_error("startprob must be 1-dimensional");
  const auto n = startprob.shape(0);
  require_shape(transmat, {n, n}, "transmat");
  hmm::GmmHmm m = hmm::make_model(int(n), 1, 1, hmm::CovarianceType::diagonal, hmm::Topology::ergodic);
  for (py::ssize_t i = 0; i < n; ++i) {
    m.log_initial(i) = log_or_minus_infinity(startprob.at(i));
    for (py::ssize_t j = 0; j < n; ++j) m.log_transition(i, j) = log_or_minus_infinity(transmat.at(i, j));
  }
  return hmm::make_chain(m);
}

// A vector or a (column-major) matrix as a NumPy array (copied).
py::array_t<double> vector_array(const Eigen::VectorXd& v) { return py::array_t<double>(v.size(), v.data()); }
py::array_t<double> matrix_array(const Eigen::MatrixXd& m) { return to_array(RowMatrix(m)); }

// N and M of one E-step's statistics (K = N·M components).
std::pair<py::ssize_t, py::ssize_t> states_and_mixtures(const hmm::ExpectedStatistics& e) {
  const py::ssize_t n = e.initial.size();
  return {n, n > 0 ? e.components.occupancy.size() / n : 0};
}

// Baum-Welch's E-step kept between iterations (buffers, workspaces, threads): the
// package sets the parameters of its own M-step, then asks for the next statistics.
struct Trainer {
  hmm::GmmHmm model;
  hmm::SequenceSet data;
  std::unique_ptr<hmm::BaumWelch> engine;
};

}  // namespace

void bind_hmm(py::module_& module) {
  // A GMM-HMM from hmmlearn-style parameters, bound once: every engine call takes one.
  py::class_<hmm::GmmHmm>(module, "GmmHmm")
      .def(py::init(&make_model), py::arg("startprob"), py::arg("transmat"), py::arg("weights"), py::arg("means"), py::arg("covars"),
           py::arg("covariance"))
      .def_readonly("states", &hmm::GmmHmm::states)
      .def_readonly("mixtures", &hmm::GmmHmm::mixtures)
      .def_readonly("dim", &hmm::GmmHmm::dim)
      .def_property_readonly("covariance",
                             [](const hmm::GmmHmm& m) { return m.covariance == hmm::CovarianceType::full ? "full" : "diag"; })
      .def("parameters", &model_parameters, "(startprob, transmat, weights, means, covars, 'full' | 'diag') in the package's layout.");

  module.def(
      "posteriors",
      [](const Array& x, const std::vector<std::int64_t>& lengths, const hmm::GmmHmm& model, int threads) {
        const hmm::SequenceSet data = make_data(x, lengths, model.dim);
        hmm::Posteriors p;
        {
          py::gil_scoped_release release;
          p = hmm::posteriors(model, data, threads);
        }
        return py::make_tuple(p.log_likelihoods, to_array(std::move(p.components)));
      },
      py::arg("X"), py::arg("lengths"), py::arg("model"), py::arg("threads") = 0,
      "Per-sequence log-likelihoods and component posteriors (T×N·M).");

  // One E-step's statistics (hmm::ExpectedStatistics), read by the package's M-step: the chain's counts and,
  // per component in the package's layout, the occupancy N×M, the mean N×M×d and the covariance about it
  // N×M×d×d (full) or N×M×d (diagonal), over the frames above the posterior threshold.
  py::class_<hmm::ExpectedStatistics>(module, "ExpectedStatistics")
      .def_readonly("log_likelihood", &hmm::ExpectedStatistics::log_likelihood)
      .def_property_readonly("start", [](const hmm::ExpectedStatistics& e) { return vector_array(e.initial); }, "Σ_s γ_0(j), N.")
      .def_property_readonly("trans", [](const hmm::ExpectedStatistics& e) { return matrix_array(e.transitions); },
                             "Σ_s Σ_t ξ_t(i, j), N×N.")
      .def_property_readonly("occupancy",
                             [](const hmm::ExpectedStatistics& e) {
                               const auto [n, mix] = states_and_mixtures(e);
                               py::array_t<double> out({n, mix});
                               for (py::ssize_t i = 0; i < n; ++i)
                                 for (py::ssize_t c = 0; c < mix; ++c) out.mutable_at(i, c) = e.components.occupancy(i * mix + c);
                               return out;
                             })
      .def_property_readonly("means",
                             [](const hmm::ExpectedStatistics& e) {
                               const auto [n, mix] = states_and_mixtures(e);
                               return component_means(e.components.means, n, mix);
                             })
      .def_property_readonly("covariances",
                             [](const hmm::ExpectedStatistics& e) {
                               const auto [n, mix] = states_and_mixtures(e);
                               return component_covariances(!e.components.covariances.empty(), e.components.covariances,
                                                            e.components.variances, n, mix, e.components.means.rows());
                             })
      .def_property_readonly("kept_pairs", [](const hmm::ExpectedStatistics& e) { return e.components.kept_pairs; },
                             "(frame, component) pairs above the posterior threshold.");

  py::class_<Trainer>(module, "Trainer")
      .def(py::init([](const Array& x, const std::vector<std::int64_t>& lengths, const hmm::GmmHmm& model, double posterior_threshold,
                       int threads) {
             auto t = std::make_unique<Trainer>();
             t->model = model;
             t->data = make_data(x, lengths, t->model.dim);
             hmm::TrainingOptions o;
             o.threads = threads;
             o.posterior_threshold = posterior_threshold;
             o.regularization = {0.0, 0.0};  // the package's M-step does its own flooring
             o.tolerance = 0.0;
             t->engine = std::make_unique<hmm::BaumWelch>(t->model, t->data, o);
             return t;
           }),
           py::arg("X"), py::arg("lengths"), py::arg("model"), py::arg("posterior_threshold") = 0.0, py::arg("threads") = 0)
      .def(
          "e_step",
          [](Trainer& t, const hmm::GmmHmm& m) {
            if (m.states != t.model.states || m.mixtures != t.model.mixtures || m.dim != t.model.dim || m.covariance != t.model.covariance)
              throw py::value_error("e_step: the model's sizes changed since the trainer was made");
            t.model = m;  // the engine holds a reference to t.model
            hmm::ExpectedStatistics e;
            {
              py::gil_scoped_release release;
              t.engine->model_changed();
              e = t.engine->expectation();
            }
            return e;
          },
          py::arg("model"), "One E-step of this model on the trainer's data: its ExpectedStatistics.");

  module.def(
      "score",
      [](const Array& x, const std::vector<std::int64_t>& lengths, const hmm::GmmHmm& model, int threads) {
        const hmm::SequenceSet data = make_data(x, lengths, model.dim);
        py::gil_scoped_release release;
        return hmm::score(model, data, threads);
      },
      py::arg("X"), py::arg("lengths"), py::arg("model"), py::arg("threads") = 0, "Per-sequence log-likelihoods.");

  auto flat_states = [](const std::vector<hmm::ViterbiPath>& paths, std::int64_t frames) {
    py::array_t<std::int64_t> states(frames);
    double log_probability = 0.0;
    std::int64_t at = 0;
    for (const auto& path : paths) {
      log_probability += path.log_probability;
      for (auto q : path.states) states.mutable_at(at++) = q;
    }
    return py::make_tuple(log_probability, states);
  };
  module.def(
      "viterbi",
      [flat_states](const Array& x, const std::vector<std::int64_t>& lengths, const hmm::GmmHmm& model, int threads) {
        const hmm::SequenceSet data = make_data(x, lengths, model.dim);
        std::vector<hmm::ViterbiPath> paths;
        {
          py::gil_scoped_release release;
          paths = hmm::decode(model, data, threads);
        }
        return flat_states(paths, data.total_frames());
      },
      py::arg("X"), py::arg("lengths"), py::arg("model"), py::arg("threads") = 0,
      "Best-path log-probability (sum over sequences) and the state of every frame.");

  // The chain alone, on state log-likelihoods the caller computed (a subclass's own emissions).
  module.def(
      "chain_posteriors",
      [](const Array& log_frame, const std::vector<std::int64_t>& lengths, const Array& startprob, const Array& transmat, int threads) {
        const hmm::Chain chain = make_chain(startprob, transmat);
        const RowMatrix frames = to_matrix(log_frame, "log-likelihoods");
        const std::vector<Eigen::Index> l(lengths.begin(), lengths.end());
        hmm::ChainStatistics c;
        {
          py::gil_scoped_release release;
          c = hmm::chain_statistics(chain, l, frames, threads);
        }
        return py::make_tuple(c.log_likelihoods, to_array(std::move(c.posteriors)), vector_array(c.initial), matrix_array(c.transitions));
      },
      py::arg("log_frameprob"), py::arg("lengths"), py::arg("startprob"), py::arg("transmat"), py::arg("threads") = 0,
      "Forward-backward on given state log-likelihoods: (log-likelihood per sequence, posteriors T×N, Σγ_0, Σξ).");
  module.def(
      "chain_viterbi",
      [flat_states](const Array& log_frame, const std::vector<std::int64_t>& lengths, const Array& startprob, const Array& transmat,
                    int threads) {
        const hmm::Chain chain = make_chain(startprob, transmat);
        const RowMatrix frames = to_matrix(log_frame, "log-likelihoods");
        const std::vector<Eigen::Index> l(lengths.begin(), lengths.end());
        std::vector<hmm::ViterbiPath> paths;
        {
          py::gil_scoped_release release;
          paths = hmm::chain_viterbi(chain, l, frames, threads);
        }
        return flat_states(paths, frames.rows());
      },
      py::arg("log_frameprob"), py::arg("lengths"), py::arg("startprob"), py::arg("transmat"), py::arg("threads") = 0,
      "Viterbi on given state log-likelihoods: (best-path log-probability, the state of every frame).");

  module.def("save_model", [](const std::string& path, const hmm::GmmHmm& m) { io::save_model(path, m); }, py::arg("path"), py::arg("model"),
             "Writes a model in avmap's model format (the CLI's --init and -o files).");
  module.def("load_model", [](const std::string& path) { return io::load_model(path); }, py::arg("path"), "Reads a model file.");
  module.def("max_threads", [] { return hmm::max_worker_threads(); }, "The most worker threads a call may ask for on this machine.");
}

}  // namespace avmap::python
