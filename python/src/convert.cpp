// NumPy ⇄ engine conversions (convert.hpp).
#include "convert.hpp"

#include <cmath>
#include <limits>
#include <memory>
#include <string>

namespace avmap::python {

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

RowMatrix to_matrix(const Array& x, const char* name) {
  if (x.ndim() != 2) throw py::value_error(std::string(name) + " must be 2-dimensional (frames × dimensions)");
  RowMatrix m(x.shape(0), x.shape(1));
  auto v = x.unchecked<2>();
  for (py::ssize_t t = 0; t < x.shape(0); ++t)
    for (py::ssize_t k = 0; k < x.shape(1); ++k) m(t, k) = v(t, k);
  return m;
}

std::vector<RowMatrix> to_matrices(const std::vector<Array>& list, const char* name) {
  std::vector<RowMatrix> out;
  for (const auto& x : list) out.push_back(to_matrix(x, name));
  return out;
}

py::array_t<double> to_array(RowMatrix&& m) {
  auto* owned = new RowMatrix(std::move(m));
  py::capsule free(owned, [](void* p) { delete static_cast<RowMatrix*>(p); });
  return py::array_t<double>({owned->rows(), owned->cols()}, owned->data(), free);
}
py::array_t<double> to_array(const RowMatrix& m) { return to_array(RowMatrix(m)); }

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


}  // namespace avmap::python
