// Conversions between NumPy arrays and the engine's types, shared by the
// bind_… files of the extension (python/src).
#pragma once

#include "avmap/hmm/sequences.hpp"
#include "avmap/kernels/linalg.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <vector>

namespace avmap::python {

namespace py = pybind11;

// float64 in C or F order; anything else is converted once by pybind11.
using Array = py::array_t<double, py::array::forcecast>;

// ValueError "NAME has shape A×B, expected C×D" unless a has `shape`.
void require_shape(const Array& a, std::vector<py::ssize_t> shape, const char* name);
double log_or_minus_infinity(double p);

// A 2-D array as a row-major matrix (copied); a list of them.
RowMatrix to_matrix(const Array& x, const char* name);
std::vector<RowMatrix> to_matrices(const std::vector<Array>& list, const char* name);
// The matrix handed to NumPy without a copy: the array owns it.
py::array_t<double> to_array(RowMatrix&& m);
py::array_t<double> to_array(const RowMatrix& m);

// X as the engine's T×d row-major frames: a C-contiguous float64 array is used
// where it lies (the set holds a reference to it, released under the GIL); any
// other layout is copied once. No lengths: one sequence.
hmm::SequenceSet make_data(const Array& x, const std::vector<std::int64_t>& lengths, Eigen::Index dim);

// Per-component arrays, in the package's layout, from the engine's column-per-component
// form (component k = state i · M + mixture c): means d×K → N×M×d; covariances
// K of d×d → N×M×d×d, or variances d×K → N×M×d.
py::array_t<double> component_means(const Eigen::MatrixXd& means, py::ssize_t n, py::ssize_t mix);
py::array_t<double> component_covariances(bool full, const std::vector<Eigen::MatrixXd>& covariances, const Eigen::MatrixXd& variances,
                                          py::ssize_t n, py::ssize_t mix, py::ssize_t d);

// One bind_… per layer of the engine, each in its own file.
void bind_hmm(py::module_& module);
void bind_mappers(py::module_& module);
void bind_features(py::module_& module);
void bind_pipeline(py::module_& module);
void bind_stream(py::module_& module);

}  // namespace avmap::python
