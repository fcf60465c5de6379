// avmap._avmap: the engine calls behind the Python package (python/avmap).
// Arrays come in as float64 (C or F order; anything else is converted once by
// pybind11), the GIL is released while the engine runs, and avmap::Error is
// raised as ValueError with its message.
#include "avmap/features/metrics.hpp"
#include "avmap/features/transforms.hpp"
#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/cross_modal.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"
#include "avmap/hmm/threads.hpp"
#include "avmap/features/audio_features.hpp"
#include "avmap/io/audio.hpp"
#include "avmap/io/mapper_file.hpp"
#include "avmap/pipeline/av_model.hpp"
#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/dataset.hpp"
#include "avmap/pipeline/front_end.hpp"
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

RowMatrix to_matrix(const Array& x, const char* name) {
  if (x.ndim() != 2) throw py::value_error(std::string(name) + " must be 2-dimensional (frames × dimensions)");
  RowMatrix m(x.shape(0), x.shape(1));
  auto v = x.unchecked<2>();
  for (py::ssize_t t = 0; t < x.shape(0); ++t)
    for (py::ssize_t k = 0; k < x.shape(1); ++k) m(t, k) = v(t, k);
  return m;
}

// Per-component arrays, in the package's layout, from the engine's column-per-component
// form (component k = state i · M + mixture c): means d×K → N×M×d; covariances
// K of d×d → N×M×d×d, or variances d×K → N×M×d.
py::array_t<double> component_means(const Eigen::MatrixXd& means, py::ssize_t n, py::ssize_t mix) {
  const py::ssize_t d = means.rows();
  py::array_t<double> out({n, mix, d});
  for (py::ssize_t i = 0; i < n; ++i)
    for (py::ssize_t c = 0; c < mix; ++c)
      for (py::ssize_t k = 0; k < d; ++k) out.mutable_at(i, c, k) = means(k, i * mix + c);
  return out;
}

py::array_t<double> component_covariances(bool full, const std::vector<Eigen::MatrixXd>& covariances, const Eigen::MatrixXd& variances,
                                          py::ssize_t n, py::ssize_t mix, py::ssize_t d) {
  if (!full) return component_means(variances, n, mix);
  py::array_t<double> out({n, mix, d, d});
  for (py::ssize_t i = 0; i < n; ++i)
    for (py::ssize_t c = 0; c < mix; ++c)
      for (py::ssize_t r = 0; r < d; ++r)
        for (py::ssize_t q = 0; q < d; ++q) out.mutable_at(i, c, r, q) = covariances[std::size_t(i * mix + c)](r, q);
  return out;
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

// X as the engine's T×d row-major frames: a C-contiguous float64 array is used
// where it lies (the set holds a reference to it, released under the GIL); any
// other layout is copied once.
hmm::SequenceSet make_data(const Array& x, const std::vector<std::int64_t>& lengths, Eigen::Index dim) {
  if (x.ndim() != 2) throw py::value_error("X must be 2-dimensional (n_samples × n_features)");
  if (x.shape(1) != dim)
    throw py::value_error("X has " + std::to_string(x.shape(1)) + " features, the model " + std::to_string(dim));
  std::vector<Eigen::Index> l(lengths.begin(), lengths.end());
  if (l.empty()) l.push_back(x.shape(0));
  const bool row_major = x.flags() & py::array::c_style;
  if (!row_major) return hmm::SequenceSet(to_matrix(x, "X"), std::move(l), "X");
  std::shared_ptr<const void> owner(new py::object(x), [](const py::object* o) {
    py::gil_scoped_acquire gil;
    delete o;
  });
  return hmm::SequenceSet(std::move(owner), x.data(), x.shape(0), x.shape(1), std::move(l), "X");
}

std::vector<RowMatrix> to_matrices(const std::vector<Array>& list, const char* name) {
  std::vector<RowMatrix> out;
  for (const auto& x : list) out.push_back(to_matrix(x, name));
  return out;
}

py::dict to_dict(const features::Scores& s) {
  py::dict d;
  d["nmse"] = py::array_t<double>(s.nmse.size(), s.nmse.data());
  d["cc"] = py::array_t<double>(s.correlation.size(), s.correlation.data());
  return d;
}

// Baum-Welch's E-step kept between iterations (buffers, workspaces, threads): the
// package sets the parameters of its own M-step, then asks for the next statistics.
struct Trainer {
  hmm::GmmHmm model;
  hmm::SequenceSet data;
  std::unique_ptr<hmm::BaumWelch> engine;
};

// The matrix handed to NumPy without a copy: the array owns it.
py::array_t<double> to_array(RowMatrix&& m) {
  auto* owned = new RowMatrix(std::move(m));
  py::capsule free(owned, [](void* p) { delete static_cast<RowMatrix*>(p); });
  return py::array_t<double>({owned->rows(), owned->cols()}, owned->data(), free);
}
py::array_t<double> to_array(const RowMatrix& m) { return to_array(RowMatrix(m)); }

}  // namespace

PYBIND11_MODULE(_avmap, module) {
  module.doc() = "avmap's engine (used by the avmap package; not a public API)";
  module.attr("__version__") = AVMAP_VERSION;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const avmap::Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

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

  // Per-component statistics as arrays: occupancy N×M, means N×M×d, covariances N×M×d×d (full) or N×M×d.
  auto statistics_tuple = [](const hmm::GmmHmm& model, const std::vector<double>& log_likelihoods, const Eigen::VectorXd& initial,
                             const Eigen::MatrixXd& transitions, const hmm::ComponentStatistics& c_stats) {
    const py::ssize_t n = model.states, mix = model.mixtures, d = model.dim;
    py::array_t<double> start(n), trans({n, n}), occupancy({n, mix});
    for (py::ssize_t i = 0; i < n; ++i) {
      start.mutable_at(i) = initial(i);
      for (py::ssize_t j = 0; j < n; ++j) trans.mutable_at(i, j) = transitions(i, j);
      for (py::ssize_t c = 0; c < mix; ++c) occupancy.mutable_at(i, c) = c_stats.occupancy(i * mix + c);
    }
    const py::array_t<double> mean = component_means(c_stats.means, n, mix);
    const py::array_t<double> second = component_covariances(model.covariance == hmm::CovarianceType::full, c_stats.covariances,
                                                             c_stats.variances, n, mix, d);
    return py::make_tuple(log_likelihoods, start, trans, occupancy, mean, second);
  };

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
          [statistics_tuple](Trainer& t, const hmm::GmmHmm& m) {
            if (m.states != t.model.states || m.mixtures != t.model.mixtures || m.dim != t.model.dim || m.covariance != t.model.covariance)
              throw py::value_error("e_step: the model's sizes changed since the trainer was made");
            t.model = m;  // the engine holds a reference to t.model
            hmm::ExpectedStatistics e;
            {
              py::gil_scoped_release release;
              t.engine->model_changed();
              e = t.engine->expectation();
            }
            return statistics_tuple(t.model, {e.log_likelihood}, e.initial, e.transitions, e.components);
          },
          py::arg("model"), "One E-step of this model on the trainer's data.");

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
        py::array_t<double> start(chain.states), trans({chain.states, chain.states});
        for (int i = 0; i < chain.states; ++i) {
          start.mutable_at(i) = c.initial(i);
          for (int j = 0; j < chain.states; ++j) trans.mutable_at(i, j) = c.transitions(i, j);
        }
        return py::make_tuple(c.log_likelihoods, to_array(std::move(c.posteriors)), start, trans);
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

  // The mappers (R-HMM, LMS-HMM, HMMI) on frame-synchronous audio and visual sequences.
  py::class_<hmm::CrossModalHmm>(module, "CrossModalHmm")
      .def_property_readonly("method", [](const hmm::CrossModalHmm& m) { return std::string(hmm::to_string(m.method)); })
      .def_readonly("audio_dim", &hmm::CrossModalHmm::audio_dim)
      .def_readonly("visual_dim", &hmm::CrossModalHmm::visual_dim)
      .def(
          "synthesize",
          [](const hmm::CrossModalHmm& m, const std::vector<Array>& audio, int threads) {
            std::vector<RowMatrix> frames = to_matrices(audio, "audio");
            std::vector<RowMatrix> out;
            std::vector<hmm::SynthesisReport> reports;
            {
              py::gil_scoped_release release;
              out = m.synthesize(hmm::SequenceSet::concatenate(frames, "audio"), threads, &reports);
            }
            py::list result;
            for (auto& o : out) result.append(to_array(std::move(o)));
            py::list iterations;
            for (const auto& r : reports) iterations.append(r.hmmi_iterations);
            return py::make_tuple(result, iterations);
          },
          py::arg("audio"), py::arg("threads") = 0, "The visual trajectory of every audio sequence, and HMMI's iterations for each.");

  module.def(
      "train_mapper",
      [](const std::vector<Array>& audio, const std::vector<Array>& visual, const std::string& method, int states, int mixtures,
         const std::string& covariance, int iterations, double tolerance, std::uint64_t seed, int threads) {
        const hmm::SequenceSet a = hmm::SequenceSet::concatenate(to_matrices(audio, "audio"), "audio");
        const hmm::SequenceSet v = hmm::SequenceSet::concatenate(to_matrices(visual, "visual"), "visual");
        hmm::MapperOptions o;
        o.method = hmm::parse_mapping_method(method, "Mapper");
        o.states = states;
        o.mixtures = mixtures;
        o.covariance = hmm::parse_covariance_type(covariance, "Mapper");
        o.training.max_iterations = iterations;
        o.training.tolerance = tolerance;
        o.training.threads = threads;
        o.initialization.seed = seed;
        hmm::TrainingReport report;
        hmm::CrossModalHmm mapper;
        {
          py::gil_scoped_release release;
          mapper = hmm::train_mapper(a, v, o, {}, &report);
        }
        std::vector<double> history;
        for (const auto& r : report.iterations) history.push_back(r.log_likelihood);
        return py::make_tuple(mapper, history, report.converged);
      },
      py::arg("audio"), py::arg("visual"), py::arg("method"), py::arg("states"), py::arg("mixtures"), py::arg("covariance"),
      py::arg("iterations"), py::arg("tolerance"), py::arg("seed"), py::arg("threads") = 0,
      "Trains a mapper: (mapper, log-likelihood per iteration, converged).");
  module.def("save_mapper", [](const std::string& path, const hmm::CrossModalHmm& m) { io::save_mapper(path, m); }, py::arg("path"),
             py::arg("mapper"));
  module.def("load_mapper", [](const std::string& path) { return io::load_mapper(path); }, py::arg("path"));

  // Fu et al. eq. 8 scores.
  module.def(
      "metrics_score",
      [](const Array& predicted, const Array& truth) {
        return to_dict(features::score(to_matrix(predicted, "predicted"), to_matrix(truth, "truth")));
      },
      py::arg("predicted"), py::arg("truth"));
  module.def(
      "metrics_evaluate",
      [](const std::vector<Array>& predicted, const std::vector<Array>& truth, bool mean_filter) {
        const features::Evaluation e = features::evaluate(to_matrices(predicted, "predicted"), to_matrices(truth, "truth"), mean_filter);
        py::list per_sentence;
        for (const auto& s : e.per_sentence) per_sentence.append(to_dict(s));
        py::dict d;
        d["per_sentence"] = per_sentence;
        d["pooled"] = to_dict(e.pooled);
        d["sentence_mean"] = to_dict(e.sentence_mean);
        return d;
      },
      py::arg("predicted"), py::arg("truth"), py::arg("mean_filter") = false);
  module.def("mean_filter3", [](const Array& x) { return to_array(features::mean_filter3(to_matrix(x, "x"))); }, py::arg("x"));

  // The audio-visual bundle of `avmap train`.
  auto prediction = [](const pipeline::AvModel& m, const pipeline::AvModel::Prediction& p) {
    py::dict d;
    d["components"] = to_array(p.components);
    d["positions"] = to_array(p.positions);
    d["articulators"] = to_array(p.articulators);
    d["channels"] = m.layout.channels;
    d["articulator_names"] = pipeline::articulator_names(m.layout);
    d["frame_rate"] = m.front_end.audio.framing.frame_rate;
    return d;
  };
  py::class_<pipeline::AvModel>(module, "AvModel")
      .def_readonly("features", &pipeline::AvModel::features)
      .def_readonly("context", &pipeline::AvModel::context)
      .def_readonly("motion_format", &pipeline::AvModel::motion_format)
      .def_readonly("corpus", &pipeline::AvModel::corpus)
      .def_readonly("trained_on", &pipeline::AvModel::trained_on)
      .def_property_readonly("method", [](const pipeline::AvModel& m) { return std::string(hmm::to_string(m.mapper.method)); })
      .def_property_readonly("front_end", [](const pipeline::AvModel& m) { return pipeline::to_json(m.front_end).dump(); })
      .def(
          "predict_wav",
          [prediction](const pipeline::AvModel& m, const std::string& path) {
            pipeline::AvModel::Prediction p;
            {
              py::gil_scoped_release release;
              p = m.predict(io::read_audio(path), path);
            }
            return prediction(m, p);
          },
          py::arg("path"))
      .def(
          "predict_audio",
          [prediction](const pipeline::AvModel& m, const py::array_t<double, py::array::forcecast>& samples, double rate) {
            if (samples.ndim() != 1) throw py::value_error("samples must be 1-dimensional (mono, full scale ±1)");
            io::Audio audio{std::vector<double>(samples.data(), samples.data() + samples.size()), rate};
            pipeline::AvModel::Prediction p;
            {
              py::gil_scoped_release release;
              p = m.predict(audio, "audio");
            }
            return prediction(m, p);
          },
          py::arg("samples"), py::arg("sample_rate"));
  module.def("load_av_model", [](const std::string& path) { return pipeline::load_av_model(path); }, py::arg("path"));

  // The front end: one feature set of a recording.
  module.def(
      "audio_features",
      [](const py::array_t<double, py::array::forcecast>& samples, double rate, const std::string& set, bool context,
         const std::string& front_end_json) {
        if (samples.ndim() != 1) throw py::value_error("samples must be 1-dimensional (mono, full scale ±1)");
        const pipeline::FrontEnd fe = front_end_json.empty() ? pipeline::FrontEnd{}
                                                             : pipeline::front_end_from_json(nlohmann::json::parse(front_end_json), "front_end");
        pipeline::validate(fe, "front_end");
        const features::FeatureSet which = features::parse_feature_set(set, "features");
        io::Audio audio{std::vector<double>(samples.data(), samples.data() + samples.size()), rate};
        RowMatrix x;
        {
          py::gil_scoped_release release;
          x = features::feature_matrix(pipeline::extract_audio_features(fe, audio, "audio"), which, context, fe.audio.context);
        }
        return to_array(std::move(x));
      },
      py::arg("samples"), py::arg("sample_rate"), py::arg("set"), py::arg("context"), py::arg("front_end") = "");
  // The paper's LDA of COMB (classes: k-means codewords of the visual vectors) and the visual PCA.
  py::class_<features::LinearDiscriminant>(module, "LinearDiscriminant")
      .def_static(
          "fit_to_visual",
          [](const std::vector<Array>& audio, const std::vector<Array>& visual, int dims, int codewords, std::uint64_t seed) {
            const hmm::SequenceSet a = hmm::SequenceSet::concatenate(to_matrices(audio, "audio"), "audio");
            const hmm::SequenceSet v = hmm::SequenceSet::concatenate(to_matrices(visual, "visual"), "visual");
            hmm::check_pairs(a, v, "LDA");
            py::gil_scoped_release release;
            return features::LinearDiscriminant::fit_to_visual(a.frames(), v.frames(), dims, codewords, seed);
          },
          py::arg("audio"), py::arg("visual"), py::arg("dims") = 10, py::arg("codewords") = 32, py::arg("seed") = 0)
      .def("apply", [](const features::LinearDiscriminant& l, const Array& x) { return to_array(l.apply(to_matrix(x, "x"))); }, py::arg("x"))
      .def_property_readonly("eigenvalues", [](const features::LinearDiscriminant& l) {
        return py::array_t<double>(l.eigenvalues.size(), l.eigenvalues.data());
      });
  py::class_<features::PrincipalComponents>(module, "PrincipalComponents")
      .def_static(
          "fit",
          [](const std::vector<Array>& training, int dims) { return features::PrincipalComponents::fit(to_matrices(training, "training"), dims); },
          py::arg("training"), py::arg("dims"))
      .def("project", [](const features::PrincipalComponents& p, const Array& x) { return to_array(p.project(to_matrix(x, "x"))); },
           py::arg("x"))
      .def("back_project",
           [](const features::PrincipalComponents& p, const Array& z) { return to_array(p.back_project(to_matrix(z, "z"))); }, py::arg("z"))
      .def_readonly("explained", &features::PrincipalComponents::explained)
      .def_property_readonly("variances", [](const features::PrincipalComponents& p) {
        return py::array_t<double>(p.variances.size(), p.variances.data());
      });

  module.def("default_front_end", [] { return pipeline::to_json(pipeline::FrontEnd{}).dump(); });
  module.def("max_threads", [] { return hmm::max_worker_threads(); }, "The most worker threads a call may ask for on this machine.");
  module.def("read_wav", [](const std::string& path) {
    const io::Audio a = io::read_audio(path);
    return py::make_tuple(py::array_t<double>(py::ssize_t(a.samples.size()), a.samples.data()), a.sample_rate);
  });

  // Corpora: a manifest or a STEM-E2VA folder, read into arrays: as recorded (audio samples, motion at its own
  // rate), or frame-synchronous as the CLI trains on them (a feature set and the visual vectors at the front
  // end's frame rate, through the corpus policy and the feature cache).
  module.def(
      "read_corpus",
      [](const std::string& manifest, const std::string& stem_e2va, const std::string& split, const std::vector<std::string>& speakers,
         const std::vector<std::string>& ids, double tolerance, bool strict, const std::string& feature_set, bool context,
         const std::string& front_end_json, const std::string& cache, int threads) {
        const pipeline::Corpus corpus = manifest.empty() ? pipeline::stem_e2va(stem_e2va) : pipeline::load_manifest(manifest);
        const std::vector<pipeline::Utterance> chosen = pipeline::select_utterances(corpus, split, speakers, ids, "corpus.read");
        py::list out, skipped, warnings;
        auto common = [&](py::dict& d, const pipeline::Utterance& u) {
          d["id"] = u.id;
          d["speaker"] = u.speaker;
          d["split"] = u.split;
          d["text"] = u.text;
          d["take"] = u.take;
          d["channels"] = corpus.layout.channels;
        };
        if (feature_set.empty()) {
          for (const auto& u : chosen) {
            const pipeline::LoadedUtterance l = pipeline::load_utterance(corpus, u, 0.0, tolerance);
            py::dict d;
            common(d, u);
            d["audio"] = py::array_t<double>(py::ssize_t(l.audio.samples.size()), l.audio.samples.data());
            d["sample_rate"] = l.audio.sample_rate;
            d["visual"] = to_array(pipeline::select_channels(l.motion, corpus.layout.channels, u.id));
            d["motion_rate"] = l.motion.rate;
            out.append(d);
          }
          return py::make_tuple(out, skipped, warnings);
        }
        if (feature_set == "lda") throw py::value_error("corpus.read: 'lda' is fitted on a training split; read 'comb' and fit features.lda");
        const features::FeatureSet which = features::parse_feature_set(feature_set, "corpus.read");
        pipeline::DatasetOptions o;
        o.front_end = front_end_json.empty() ? pipeline::FrontEnd{} : pipeline::front_end_from_json(nlohmann::json::parse(front_end_json), "front_end");
        pipeline::validate(o.front_end, "front_end");
        o.policy.length_tolerance = tolerance;
        o.policy.strict = strict;
        o.cache = cache;
        o.threads = threads;
        pipeline::Dataset data;
        {
          py::gil_scoped_release release;
          data = pipeline::load_dataset(corpus, chosen, o, "corpus.read");
        }
        const auto names = pipeline::articulator_names(corpus.layout);
        for (const auto& streams : data.utterances) {
          const auto u = std::find_if(chosen.begin(), chosen.end(), [&](const auto& x) { return x.id == streams.id; });
          py::dict d;
          common(d, *u);
          d["audio"] = to_array(features::feature_matrix(streams.audio, which, context, o.front_end.audio.context));
          d["visual"] = to_array(RowMatrix(streams.visual));
          d["articulators"] = to_array(RowMatrix(streams.articulators));
          d["articulator_names"] = names;
          d["frame_rate"] = o.front_end.audio.framing.frame_rate;
          d["features"] = feature_set;
          out.append(d);
        }
        for (const auto& k : data.skipped) skipped.append(py::make_tuple(k.id, k.reason));
        for (const auto& w : data.warnings) warnings.append(w);
        return py::make_tuple(out, skipped, warnings);
      },
      py::arg("manifest"), py::arg("stem_e2va"), py::arg("split"), py::arg("speakers"), py::arg("ids"), py::arg("tolerance"),
      py::arg("strict"), py::arg("features"), py::arg("context"), py::arg("front_end"), py::arg("cache"), py::arg("threads"));

}
