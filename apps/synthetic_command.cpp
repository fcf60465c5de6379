// avmap synthetic: the paper's synthetic-data experiment (Fu et al. 2005 §III).
#include "commands.hpp"

#include "avmap/io/files.hpp"
#include "avmap/pipeline/synthetic_experiment.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <memory>

namespace avmap::apps {
namespace {

struct SyntheticCommandOptions {
  std::string out;
  pipeline::SyntheticExperimentOptions experiment;
};

nlohmann::json matrix_json(const Eigen::Ref<const Eigen::MatrixXd>& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

// Means (components × dims) and covariances (components × dims × dims) of
// dimensions [first, first + count) of a model.
nlohmann::json gaussians_json(const hmm::GmmHmm& model, int first, int count) {
  const hmm::GmmHmm part = hmm::marginal(model, first, count);
  nlohmann::json covs = nlohmann::json::array();
  for (int k = 0; k < part.components(); ++k) covs.push_back(matrix_json(part.covariance_of(k)));
  return {{"means", matrix_json(part.means.transpose())}, {"covariances", covs}};
}

void run_synthetic(const SyntheticCommandOptions& options, const Output& output) {
  const pipeline::SyntheticExperimentOptions& o = options.experiment;
  if (o.states < 1) fail("synthetic: --states must be at least 1");
  nlohmann::json report = {{"states", o.states},   {"noise", o.noise}, {"seed", o.seed},
                           {"train_sequences", o.train_sequences}, {"test_sequences", o.test_sequences},
                           {"length", o.length}, {"ratios", nlohmann::json::object()}};
  std::string table =
      "| ratio | method | CC x | CC y | CC mean | NMSE x | NMSE y | NMSE mean | roughness |\n"
      "|---|---|---|---|---|---|---|---|---|\n";
  if (!output.quiet && !output.json)
    std::printf("synthetic: %d-state, 1-Gaussian full-covariance models; %d training and %d test sequences of %d frames, noise %.3g\n",
                o.states, o.train_sequences, o.test_sequences, o.length, o.noise);
  for (const pipeline::SyntheticCase& the_case : pipeline::paper_synthetic_cases()) {
    const pipeline::SyntheticCaseResult r = pipeline::run_synthetic_case(the_case, o);
    nlohmann::json entry = {
        {"train_audio", matrix_json(r.train.audio[0])},
        {"train_visual", matrix_json(r.train.visual[0])},
        {"test_audio", matrix_json(r.test.audio[0])},
        {"test_visual", matrix_json(r.test.visual[0])},
        {"rhmm_model", {{"audio", gaussians_json(r.rhmm.audio, 0, 2)}, {"visual", gaussians_json(r.rhmm.visual, 0, 2)}}},
        {"joint_model", {{"audio", gaussians_json(r.joint.joint, 0, 2)}, {"visual", gaussians_json(r.joint.joint, 2, 2)}}},
        {"training_iterations",
         {{"rhmm", r.rhmm_training.iterations.size()}, {"joint", r.joint_training.iterations.size()},
          {"trajectory", r.trajectory_training.iterations.size()}}},
        {"methods", nlohmann::json::object()}};
    for (const pipeline::SyntheticMethodResult& m : r.methods) {
      const features::Scores& pooled = m.evaluation.pooled;
      const std::string name(hmm::to_string(m.method));
      int hmmi_iterations = 0;
      for (const auto& rep : m.reports) hmmi_iterations = std::max(hmmi_iterations, rep.hmmi_iterations);
      entry["methods"][name] = {{"cc", {pooled.correlation(0), pooled.correlation(1)}},
                                {"roughness", m.roughness},
                                {"nmse", {pooled.nmse(0), pooled.nmse(1)}},
                                {"cc_mean", pooled.correlation.mean()},
                                {"nmse_mean", pooled.nmse.mean()},
                                {"prediction", matrix_json(m.predictions[0])},
                                {"hmmi_max_iterations_used", hmmi_iterations},
                                {"hmmi_log_likelihoods", m.reports[0].log_likelihoods}};
      table += fmt::format("| {} | {} | {:.4f} | {:.4f} | {:.4f} | {:.4f} | {:.4f} | {:.4f} | {:.3f} |\n", the_case.name,
                           hmm::display_name(m.method), pooled.correlation(0), pooled.correlation(1), pooled.correlation.mean(),
                           pooled.nmse(0), pooled.nmse(1), pooled.nmse.mean(), m.roughness);
      if (output.json)
        std::printf("%s\n", nlohmann::json({{"case", the_case.name}, {"method", name}, {"cc_mean", pooled.correlation.mean()},
                                            {"nmse_mean", pooled.nmse.mean()}, {"roughness", m.roughness}})
                                .dump()
                                .c_str());
    }
    report["ratios"][the_case.name] = entry;
  }
  if (!output.json) std::printf("\n%s", table.c_str());
  if (!options.out.empty()) {
    std::filesystem::create_directories(options.out);
    io::write_file_atomically(std::filesystem::path(options.out) / "synthetic.json", report.dump());
    io::write_file_atomically(std::filesystem::path(options.out) / "table.md", table);
    if (!output.quiet && !output.json)
      std::printf("\nsynthetic: wrote %s/synthetic.json and %s/table.md\n", options.out.c_str(), options.out.c_str());
  }
}

}  // namespace

void add_synthetic_command(CLI::App& app, const Output& output) {
  auto options = std::make_shared<SyntheticCommandOptions>();
  pipeline::SyntheticExperimentOptions* o = &options->experiment;
  CLI::App* c = app.add_subcommand("synthetic", "The paper's synthetic experiment: circles (audio) to figure eight (video)");
  c->add_option("--out", options->out, "Folder for synthetic.json (numbers for the figures) and table.md");
  c->add_option("--states", o->states, "HMM states (paper: 8)");
  c->add_option("--train-sequences", o->train_sequences, "Training sequences per ratio");
  c->add_option("--test-sequences", o->test_sequences, "Test sequences per ratio");
  c->add_option("--length", o->length, "Frames per sequence");
  c->add_option("--noise", o->noise, "Standard deviation of the noise on both streams");
  c->add_option("--seed", o->seed, "Seed of the data and the k-means initialisation");
  add_threads_option(c, o->threads);
  c->callback(on_root([options, &output] { run_synthetic(*options, output); }));
}

}  // namespace avmap::apps
