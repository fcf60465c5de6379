// The mappers' bindings: R-HMM, LMS-HMM and HMMI (and their trajectory
// forms) trained on frame-synchronous audio and visual sequences, synthesis,
// and mapper files.
#include "convert.hpp"

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/io/mapper_file.hpp"

#include <pybind11/stl.h>

#include <string>

namespace avmap::python {

void bind_mappers(py::module_& module) {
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
}

}  // namespace avmap::python
