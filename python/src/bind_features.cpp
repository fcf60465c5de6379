// The features layer's bindings: Fu et al.'s scores (eq. 8) and mean
// filter, the LDA of COMB and the visual PCA.
#include "convert.hpp"

#include "avmap/features/metrics.hpp"
#include "avmap/features/transforms.hpp"
#include "avmap/hmm/cross_modal.hpp"

#include <pybind11/stl.h>

#include <string>

namespace avmap::python {
namespace {

py::dict to_dict(const features::Scores& s) {
  py::dict d;
  d["nmse"] = py::array_t<double>(s.nmse.size(), s.nmse.data());
  d["cc"] = py::array_t<double>(s.correlation.size(), s.correlation.data());
  return d;
}

}  // namespace

void bind_features(py::module_& module) {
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

}

}  // namespace avmap::python
