#include "avmap/io/mapper_file.hpp"

#include "avmap/io/json_fields.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"

#include <nlohmann/json.hpp>

namespace avmap::io {

void add_mapper_members(NpzMembers& members, const hmm::CrossModalHmm& m) {
  hmm::validate(m, "save_mapper");
  const nlohmann::json meta = {{"format", kMapperFormatName},
                               {"version", kMapperFormatVersion},
                               {"method", hmm::to_string(m.method)},
                               {"audio_dim", m.audio_dim},
                               {"visual_dim", m.visual_dim},
                               {"hmmi_max_iterations", m.hmmi.max_iterations},
                               {"hmmi_tolerance", m.hmmi.tolerance},
                               {"regularization", {{"method", kernels::to_string(m.regularization.method)},
                                                   {"relative_floor", m.regularization.relative_floor},
                                                   {"diagonal_prior", m.regularization.diagonal_prior},
                                                   {"shrinkage_frames", m.regularization.shrinkage_frames}}}};
  members.emplace_back("meta", format_npy_bytes(meta.dump()));
  if (m.method == hmm::MappingMethod::rhmm) {
    add_model_members(members, m.visual, "visual/");
    add_model_members(members, m.audio, "audio/");
  } else {
    add_model_members(members, m.joint, "joint/");
  }
}

hmm::CrossModalHmm mapper_from_members(const std::map<std::string, NpyArray>& arrays, std::string_view where) {
  const auto it = arrays.find("meta");
  if (it == arrays.end()) fail("{}: not an avmap mapper (no 'meta' member)", where);
  hmm::CrossModalHmm m;
  try {
    const nlohmann::json meta = nlohmann::json::parse(it->second.to_bytes_string(where));
    const std::string format = meta.at("format").get<std::string>();
    if (format != kMapperFormatName) fail("{}: not an avmap mapper (format '{}')", where, format);
    const int version = int_field(meta, "version", where, 0, 1 << 30);
    if (version != kMapperFormatVersion)
      fail("{}: mapper file format version {}; this avmap reads version {}", where, version, kMapperFormatVersion);
    m.method = hmm::parse_mapping_method(meta.at("method").get<std::string>(), where);
    m.audio_dim = int_field(meta, "audio_dim", where, 1, 1 << 20);
    m.visual_dim = int_field(meta, "visual_dim", where, 1, 1 << 20);
    m.hmmi.max_iterations = int_field(meta, "hmmi_max_iterations", where, 0, 1 << 30);
    m.hmmi.tolerance = number_field(meta, "hmmi_tolerance", where);
    if (meta.contains("regularization")) {  // files written before it was recorded: the defaults of their time
      const auto& r = meta.at("regularization");
      m.regularization.method = kernels::parse_regularization_method(r.at("method").get<std::string>(), where);
      m.regularization.relative_floor = number_field(r, "relative_floor", where);
      m.regularization.diagonal_prior = number_field(r, "diagonal_prior", where);
      m.regularization.shrinkage_frames = number_field(r, "shrinkage_frames", where);
    }
  } catch (const nlohmann::json::exception& e) {
    fail("{}: mapper header is invalid: {}", where, e.what());
  }
  if (m.method == hmm::MappingMethod::rhmm) {
    m.visual = model_from_members(arrays, "visual/", where);
    m.audio = model_from_members(arrays, "audio/", where);
  } else {
    m.joint = model_from_members(arrays, "joint/", where);
    if (m.audio_dim < 1 || m.audio_dim >= m.joint.dim)
      fail("{}: audio dimension {} for a joint model of dimension {}", where, m.audio_dim, m.joint.dim);
    m.audio = hmm::marginal(m.joint, 0, m.audio_dim);
  }
  hmm::validate(m, where);
  hmm::validate(m.regularization, where);
  try {
    m.prepare();
  } catch (const Error& e) {
    fail("{}: {}", where, e.what());
  }
  return m;
}

void save_mapper(const std::filesystem::path& path, const hmm::CrossModalHmm& mapper) {
  NpzMembers members;
  add_mapper_members(members, mapper);
  write_npz(path, members);
}

hmm::CrossModalHmm load_mapper(const std::filesystem::path& path) {
  return mapper_from_members(read_npz(path), path.string());
}

}  // namespace avmap::io
