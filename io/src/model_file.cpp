#include "avmap/io/model_file.hpp"

#include "avmap/io/json_fields.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/linalg.hpp"

#include <nlohmann/json.hpp>

namespace avmap::io {
namespace {

std::string member(std::string_view prefix, std::string_view name) { return std::string(prefix) + std::string(name); }

const NpyArray& require(const std::map<std::string, NpyArray>& arrays, const std::string& name, std::string_view where) {
  const auto it = arrays.find(name);
  if (it == arrays.end()) fail("{}: model member '{}' is missing", where, name);
  return it->second;
}

// A float64 array of exactly `shape`, in C order.
std::vector<double> doubles(const std::map<std::string, NpyArray>& arrays, const std::string& name,
                            const std::vector<std::int64_t>& shape, std::string_view where) {
  const NpyArray& a = require(arrays, name, where);
  if (a.shape != shape) {
    std::string want, got;
    for (auto s : shape) want += fmt::format("{} ", s);
    for (auto s : a.shape) got += fmt::format("{} ", s);
    fail("{}: model member '{}' has shape ( {}), expected ( {})", where, name, got, want);
  }
  return a.to_doubles(fmt::format("{} [{}]", where, name));
}

template <class Matrix>
void fill_row_major(Matrix& m, const std::vector<double>& values) {
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(r, c) = values[std::size_t(r * m.cols() + c)];
}

}  // namespace

void add_model_members(NpzMembers& members, const hmm::GmmHmm& m, std::string_view prefix) {
  const nlohmann::json meta = {{"format", kModelFormatName},
                               {"version", kModelFormatVersion},
                               {"states", m.states},
                               {"mixtures", m.mixtures},
                               {"dim", m.dim},
                               {"covariance", hmm::to_string(m.covariance)},
                               {"topology", hmm::to_string(m.topology)}};
  const std::int64_t n = m.states, mix = m.mixtures, d = m.dim, k = m.components();
  members.emplace_back(member(prefix, "meta"), format_npy_bytes(meta.dump()));
  members.emplace_back(member(prefix, "log_initial"), format_npy(m.log_initial.data(), {n}));
  const RowMatrix transition = m.log_transition;
  members.emplace_back(member(prefix, "log_transition"), format_npy(transition.data(), {n, n}));
  const RowMatrix weights = m.log_weights;
  members.emplace_back(member(prefix, "log_weights"), format_npy(weights.data(), {n, mix}));
  // means (K, d) in C order is the column-major d×K matrix as stored.
  members.emplace_back(member(prefix, "means"), format_npy(m.means.data(), {k, d}));
  if (m.covariance == hmm::CovarianceType::full) {
    std::vector<double> all;
    all.reserve(std::size_t(k * d * d));
    for (const auto& u : m.covariances) {
      const RowMatrix row_major = u;
      all.insert(all.end(), row_major.data(), row_major.data() + row_major.size());
    }
    members.emplace_back(member(prefix, "covariances"), format_npy(all.data(), {k, d, d}));
  } else {
    members.emplace_back(member(prefix, "variances"), format_npy(m.variances.data(), {k, d}));
  }
}

hmm::GmmHmm model_from_members(const std::map<std::string, NpyArray>& arrays, std::string_view prefix,
                               std::string_view where) {
  const std::string meta_name = member(prefix, "meta");
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(require(arrays, meta_name, where).to_bytes_string(where));
  } catch (const nlohmann::json::exception& e) {
    fail("{}: model header '{}' is not valid JSON: {}", where, meta_name, e.what());
  }
  hmm::GmmHmm m;
  try {
    if (meta.at("format").get<std::string>() != kModelFormatName)
      fail("{}: not an avmap GMM-HMM (format '{}')", where, meta.at("format").get<std::string>());
    const int version = int_field(meta, "version", where, 0, 1 << 30);
    if (version != kModelFormatVersion)
      fail("{}: model file format version {}; this avmap reads version {}", where, version, kModelFormatVersion);
    m.states = int_field(meta, "states", where, 1, 1 << 30);
    m.mixtures = int_field(meta, "mixtures", where, 1, 1 << 30);
    m.dim = int_field(meta, "dim", where, 1, 1 << 30);
    m.covariance = hmm::parse_covariance_type(meta.at("covariance").get<std::string>(), where);
    m.topology = hmm::parse_topology(meta.at("topology").get<std::string>(), where);
  } catch (const nlohmann::json::exception& e) {
    fail("{}: model header is incomplete: {}", where, e.what());
  }
  if (m.states < 1 || m.mixtures < 1 || m.dim < 1)
    fail("{}: model header gives {} states, {} mixtures, dimension {}", where, m.states, m.mixtures, m.dim);
  // Every size is taken from the header only once the member holding it has that shape, so
  // nothing larger than the file is allocated.
  const std::int64_t n = m.states, mix = m.mixtures, d = m.dim, k = n * mix;
  const auto initial = doubles(arrays, member(prefix, "log_initial"), {n}, where);
  m.log_initial = Eigen::Map<const Eigen::VectorXd>(initial.data(), n);
  const auto transition = doubles(arrays, member(prefix, "log_transition"), {n, n}, where);
  m.log_transition.resize(n, n);
  fill_row_major(m.log_transition, transition);
  const auto weights = doubles(arrays, member(prefix, "log_weights"), {n, mix}, where);
  m.log_weights.resize(n, mix);
  fill_row_major(m.log_weights, weights);
  const auto means = doubles(arrays, member(prefix, "means"), {k, d}, where);
  m.means = Eigen::Map<const Eigen::MatrixXd>(means.data(), d, k);
  if (m.covariance == hmm::CovarianceType::full) {
    const auto all = doubles(arrays, member(prefix, "covariances"), {k, d, d}, where);
    for (std::int64_t c = 0; c < k; ++c) {
      Eigen::MatrixXd u(d, d);
      for (std::int64_t r = 0; r < d; ++r)
        for (std::int64_t s = 0; s < d; ++s) u(r, s) = all[std::size_t((c * d + r) * d + s)];
      m.covariances.push_back(std::move(u));
    }
  } else {
    const auto v = doubles(arrays, member(prefix, "variances"), {k, d}, where);
    m.variances = Eigen::Map<const Eigen::MatrixXd>(v.data(), d, k);
  }
  hmm::validate(m, where);
  return m;
}

void save_model(const std::filesystem::path& path, const hmm::GmmHmm& model) {
  hmm::validate(model, "save_model");
  NpzMembers members;
  add_model_members(members, model);
  write_npz(path, members);
}

hmm::GmmHmm load_model(const std::filesystem::path& path) {
  return model_from_members(read_npz(path), "", path.string());
}

}  // namespace avmap::io
