// avmap._avmap: the engine calls behind the Python package (python/avmap).
// Arrays come in as float64 (C or F order; anything else is converted once by
// pybind11), the GIL is released while the engine runs, and avmap::Error is
// raised as ValueError with its message.
#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"
#include "avmap/io/model_file.hpp"
#include "avmap/kernels/error.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <string>
#include <vector>

namespace py = pybind11;
using namespace avmap;

namespace {

using Array = py::array_t<double, py::array::forcecast>;

void require_shape(const Array& a, std::vector<py::ssize_t> shape, const char* name) {
  bool ok = a.ndim() == py::ssize_t(shape.size());
  for (std::size_t i = 0; ok && i < shape.size(); ++i) ok = a.shape(py::ssize_t(i)) == shape[i];
  if (!ok) {
    std::string want, have;
    for (auto s : shape) want += (want.empty() ? "" : "×") + std::to_string(s);
    for (py::ssize_t i = 0; i < a.ndim(); ++i) have += (have.empty() ? "" : "×") + std::to_string(a.shape(i));
    throw py::value_error(std::string(name) + " has shape " + (have.empty() ? "()" : have) + ", expected " + want);
  }
}

double log_or_minus_infinity(double p) { return p > 0.0 ? std::log(p) : -std::numeric_limits<double>::infinity(); }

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

hmm::SequenceSet make_data(const Array& x, const std::vector<std::int64_t>& lengths, Eigen::Index dim) {
  if (x.ndim() != 2) throw py::value_error("X must be 2-dimensional (n_samples × n_features)");
  if (x.shape(1) != dim)
    throw py::value_error("X has " + std::to_string(x.shape(1)) + " features, the model " + std::to_string(dim));
  RowMatrix frames(x.shape(0), x.shape(1));
  auto v = x.unchecked<2>();
  for (py::ssize_t t = 0; t < x.shape(0); ++t)
    for (py::ssize_t k = 0; k < x.shape(1); ++k) frames(t, k) = v(t, k);
  std::vector<Eigen::Index> l(lengths.begin(), lengths.end());
  if (l.empty()) l.push_back(x.shape(0));
  return hmm::SequenceSet(std::move(frames), std::move(l), "X");
}

py::array_t<double> to_array(const RowMatrix& m) {
  py::array_t<double> out({m.rows(), m.cols()});
  std::copy(m.data(), m.data() + m.size(), out.mutable_data());
  return out;
}

}  // namespace

PYBIND11_MODULE(_avmap, module) {
  module.doc() = "avmap's engine (used by the avmap package; not a public API)";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const avmap::Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  module.def(
      "posteriors",
      [](const Array& x, const std::vector<std::int64_t>& lengths, const Array& startprob, const Array& transmat, const Array& weights,
         const Array& means, const Array& covars, const std::string& covariance, int threads) {
        const hmm::GmmHmm model = make_model(startprob, transmat, weights, means, covars, covariance);
        const hmm::SequenceSet data = make_data(x, lengths, model.dim);
        hmm::Posteriors p;
        {
          py::gil_scoped_release release;
          p = hmm::posteriors(model, data, threads, hmm::DensityForm::automatic, true);
        }
        py::array_t<double> start(model.states), trans({model.states, model.states});
        std::copy(p.initial_counts.data(), p.initial_counts.data() + model.states, start.mutable_data());
        for (int i = 0; i < model.states; ++i)
          for (int j = 0; j < model.states; ++j) trans.mutable_at(i, j) = p.transition_counts(i, j);
        return py::make_tuple(p.log_likelihoods, to_array(p.components), start, trans);
      },
      py::arg("X"), py::arg("lengths"), py::arg("startprob"), py::arg("transmat"), py::arg("weights"), py::arg("means"),
      py::arg("covars"), py::arg("covariance"), py::arg("threads") = 0,
      "Per-sequence log-likelihoods, component posteriors (T×N·M), expected initial (N) and transition (N×N) counts.");

  module.def(
      "e_step",
      [](const Array& x, const std::vector<std::int64_t>& lengths, const Array& startprob, const Array& transmat, const Array& weights,
         const Array& means, const Array& covars, const std::string& covariance, double posterior_threshold, int threads) {
        const hmm::GmmHmm model = make_model(startprob, transmat, weights, means, covars, covariance);
        const hmm::SequenceSet data = make_data(x, lengths, model.dim);
        hmm::Posteriors p;
        hmm::ComponentStatistics c_stats;
        {
          py::gil_scoped_release release;
          p = hmm::posteriors(model, data, threads, hmm::DensityForm::automatic, true);
          c_stats = hmm::component_statistics(data, p.components, model.covariance, posterior_threshold, threads);
        }
        const py::ssize_t n = model.states, mix = model.mixtures, d = model.dim;
        py::array_t<double> start(n), trans({n, n}), occupancy({n, mix}), mean({n, mix, d});
        for (py::ssize_t i = 0; i < n; ++i) {
          start.mutable_at(i) = p.initial_counts(i);
          for (py::ssize_t j = 0; j < n; ++j) trans.mutable_at(i, j) = p.transition_counts(i, j);
          for (py::ssize_t c = 0; c < mix; ++c) {
            occupancy.mutable_at(i, c) = c_stats.occupancy(i * mix + c);
            for (py::ssize_t k = 0; k < d; ++k) mean.mutable_at(i, c, k) = c_stats.means(k, i * mix + c);
          }
        }
        py::array_t<double> second;
        if (model.covariance == hmm::CovarianceType::full) {
          second = py::array_t<double>({n, mix, d, d});
          for (py::ssize_t i = 0; i < n; ++i)
            for (py::ssize_t c = 0; c < mix; ++c)
              for (py::ssize_t r = 0; r < d; ++r)
                for (py::ssize_t q = 0; q < d; ++q) second.mutable_at(i, c, r, q) = c_stats.covariances[std::size_t(i * mix + c)](r, q);
        } else {
          second = py::array_t<double>({n, mix, d});
          for (py::ssize_t i = 0; i < n; ++i)
            for (py::ssize_t c = 0; c < mix; ++c)
              for (py::ssize_t k = 0; k < d; ++k) second.mutable_at(i, c, k) = c_stats.variances(k, i * mix + c);
        }
        return py::make_tuple(p.log_likelihoods, start, trans, occupancy, mean, second);
      },
      py::arg("X"), py::arg("lengths"), py::arg("startprob"), py::arg("transmat"), py::arg("weights"), py::arg("means"),
      py::arg("covars"), py::arg("covariance"), py::arg("posterior_threshold") = 0.0, py::arg("threads") = 0,
      "One E-step: per-sequence log-likelihoods, expected initial (N) and transition (N×N) counts, and per component the "
      "occupancy n (N×M), the posterior mean (N×M×d) and the covariance about it (N×M×d×d full, N×M×d diag), over the "
      "frames whose posterior exceeds posterior_threshold.");

  module.def(
      "score",
      [](const Array& x, const std::vector<std::int64_t>& lengths, const Array& startprob, const Array& transmat, const Array& weights,
         const Array& means, const Array& covars, const std::string& covariance, int threads) {
        const hmm::GmmHmm model = make_model(startprob, transmat, weights, means, covars, covariance);
        const hmm::SequenceSet data = make_data(x, lengths, model.dim);
        py::gil_scoped_release release;
        return hmm::score(model, data, threads);
      },
      py::arg("X"), py::arg("lengths"), py::arg("startprob"), py::arg("transmat"), py::arg("weights"), py::arg("means"),
      py::arg("covars"), py::arg("covariance"), py::arg("threads") = 0, "Per-sequence log-likelihoods.");

  module.def(
      "viterbi",
      [](const Array& x, const std::vector<std::int64_t>& lengths, const Array& startprob, const Array& transmat, const Array& weights,
         const Array& means, const Array& covars, const std::string& covariance, int threads) {
        const hmm::GmmHmm model = make_model(startprob, transmat, weights, means, covars, covariance);
        const hmm::SequenceSet data = make_data(x, lengths, model.dim);
        std::vector<hmm::ViterbiPath> paths;
        {
          py::gil_scoped_release release;
          paths = hmm::decode(model, data, threads);
        }
        py::array_t<std::int64_t> states(data.total_frames());
        double log_probability = 0.0;
        std::int64_t at = 0;
        for (const auto& path : paths) {
          log_probability += path.log_probability;
          for (auto q : path.states) states.mutable_at(at++) = q;
        }
        return py::make_tuple(log_probability, states);
      },
      py::arg("X"), py::arg("lengths"), py::arg("startprob"), py::arg("transmat"), py::arg("weights"), py::arg("means"),
      py::arg("covars"), py::arg("covariance"), py::arg("threads") = 0, "Best-path log-probability (sum over sequences) and the state of every frame.");

  module.def(
      "save_model",
      [](const std::string& path, const Array& startprob, const Array& transmat, const Array& weights, const Array& means,
         const Array& covars, const std::string& covariance) {
        io::save_model(path, make_model(startprob, transmat, weights, means, covars, covariance));
      },
      py::arg("path"), py::arg("startprob"), py::arg("transmat"), py::arg("weights"), py::arg("means"), py::arg("covars"),
      py::arg("covariance"), "Writes a model in avmap's model format (the CLI's --init and -o files).");

  module.def(
      "load_model",
      [](const std::string& path) {
        const hmm::GmmHmm m = io::load_model(path);
        const py::ssize_t n = m.states, mix = m.mixtures, d = m.dim;
        py::array_t<double> start(n), trans({n, n}), weights({n, mix}), means({n, mix, d});
        for (py::ssize_t i = 0; i < n; ++i) {
          start.mutable_at(i) = std::exp(m.log_initial(i));
          for (py::ssize_t j = 0; j < n; ++j) trans.mutable_at(i, j) = std::exp(m.log_transition(i, j));
          for (py::ssize_t c = 0; c < mix; ++c) {
            weights.mutable_at(i, c) = std::exp(m.log_weights(i, c));
            for (py::ssize_t k = 0; k < d; ++k) means.mutable_at(i, c, k) = m.means(k, i * mix + c);
          }
        }
        py::array_t<double> covars;
        if (m.covariance == hmm::CovarianceType::full) {
          covars = py::array_t<double>({n, mix, d, d});
          for (py::ssize_t i = 0; i < n; ++i)
            for (py::ssize_t c = 0; c < mix; ++c)
              for (py::ssize_t r = 0; r < d; ++r)
                for (py::ssize_t q = 0; q < d; ++q) covars.mutable_at(i, c, r, q) = m.covariances[std::size_t(i * mix + c)](r, q);
        } else {
          covars = py::array_t<double>({n, mix, d});
          for (py::ssize_t i = 0; i < n; ++i)
            for (py::ssize_t c = 0; c < mix; ++c)
              for (py::ssize_t k = 0; k < d; ++k) covars.mutable_at(i, c, k) = m.variances(k, i * mix + c);
        }
        return py::make_tuple(start, trans, weights, means, covars, m.covariance == hmm::CovarianceType::full ? "full" : "diag");
      },
      py::arg("path"), "Reads a model file: (startprob, transmat, weights, means, covars, 'full' | 'diag').");
}
