// avmap synthetic: the paper's synthetic-data experiment (Fu et al. 2005 §III).
#include "commands.hpp"

#include "avmap/features/metrics.hpp"
#include "avmap/features/synthetic.hpp"
#include "avmap/hmm/cross_modal.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <memory>

namespace avmap::apps {
namespace {

struct SyntheticExperiment {
  std::string out;
  int states = 8;
  int train_sequences = 20;
  int test_sequences = 5;
  int length = 200;
  double noise = 0.02;
  std::uint64_t seed = 1;
  int threads = 0;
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

// Mean squared second difference of the trajectories, ‖v_{t+1} − 2 v_t + v_{t−1}‖².
double roughness(const std::vector<RowMatrix>& trajectories) {
  double sum = 0.0;
  Eigen::Index count = 0;
  for (const auto& v : trajectories)
    for (Eigen::Index t = 1; t + 1 < v.rows(); ++t, ++count)
      sum += (v.row(t + 1) - 2.0 * v.row(t) + v.row(t - 1)).squaredNorm();
  return count ? sum / double(count) : 0.0;
}

void run_synthetic(const SyntheticExperiment& o, const Output& output) {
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
  struct Case {
    features::SpeedRatio ratio;
    double test_switch_probability;
    std::string name;
  };
  const std::vector<Case> cases = {{features::SpeedRatio::one_to_one, 0.5, "1:1"},
                                   {features::SpeedRatio::two_to_one, 0.5, "2:1"},
                                   {features::SpeedRatio::one_to_two, 0.5, "1:2"},
                                   {features::SpeedRatio::one_to_two, 0.0, "1:2 no-switch test"}};
  for (const Case& the_case : cases) {
    const features::SpeedRatio ratio = the_case.ratio;
    features::SyntheticOptions g;
    g.ratio = ratio;
    g.sequences = o.train_sequences;
    g.length = o.length;
    g.noise = o.noise;
    g.seed = o.seed;
    const features::SyntheticSet train = features::make_synthetic(g);
    g.sequences = o.test_sequences;
    g.seed = o.seed + 7919;
    g.switch_probability = the_case.test_switch_probability;
    const features::SyntheticSet test = features::make_synthetic(g);
    const hmm::SequenceSet train_audio = hmm::SequenceSet::concatenate(train.audio, "synthetic"), train_visual = hmm::SequenceSet::concatenate(train.visual, "synthetic");
    const hmm::SequenceSet test_audio = hmm::SequenceSet::concatenate(test.audio, "synthetic");

    hmm::MapperOptions options;
    options.states = o.states;
    options.mixtures = 1;
    options.covariance = hmm::CovarianceType::full;
    options.training.max_iterations = 300;
    options.training.tolerance = 1e-7;
    options.training.threads = o.threads;
    options.initialization.seed = o.seed;
    options.method = hmm::MappingMethod::rhmm;
    hmm::TrainingReport rhmm_run, joint_run;
    const hmm::CrossModalHmm rhmm = hmm::train_mapper(train_audio, train_visual, options, {}, &rhmm_run);
    options.method = hmm::MappingMethod::lms;
    const hmm::CrossModalHmm lms = hmm::train_mapper(train_audio, train_visual, options, {}, &joint_run);
    hmm::CrossModalHmm hmmi_model = lms;  // HMMI shares the LMS-HMM's joint model
    hmmi_model.method = hmm::MappingMethod::hmmi;
    const hmm::CrossModalHmm& hmmi = hmmi_model;

    nlohmann::json entry = {
        {"train_audio", matrix_json(train.audio[0])},
        {"train_visual", matrix_json(train.visual[0])},
        {"test_audio", matrix_json(test.audio[0])},
        {"test_visual", matrix_json(test.visual[0])},
        {"rhmm_model", {{"audio", gaussians_json(rhmm.audio, 0, 2)}, {"visual", gaussians_json(rhmm.visual, 0, 2)}}},
        {"joint_model", {{"audio", gaussians_json(lms.joint, 0, 2)}, {"visual", gaussians_json(lms.joint, 2, 2)}}},
        {"training_iterations", {{"rhmm", rhmm_run.iterations.size()}, {"joint", joint_run.iterations.size()}}},
        {"methods", nlohmann::json::object()}};
    for (const hmm::CrossModalHmm* mapper : {&rhmm, &lms, &hmmi}) {
      std::vector<hmm::SynthesisReport> reports;
      const std::vector<RowMatrix> predicted = mapper->synthesize(test_audio, o.threads, &reports);
      const features::Evaluation e = features::evaluate(predicted, test.visual);
      const std::string name(hmm::to_string(mapper->method));
      int hmmi_iterations = 0;
      for (const auto& r : reports) hmmi_iterations = std::max(hmmi_iterations, r.hmmi_iterations);
      const double rough = roughness(predicted) / roughness(test.visual);
      entry["methods"][name] = {{"cc", {e.pooled.correlation(0), e.pooled.correlation(1)}},
                                {"roughness", rough},
                                {"nmse", {e.pooled.nmse(0), e.pooled.nmse(1)}},
                                {"cc_mean", e.pooled.correlation.mean()},
                                {"nmse_mean", e.pooled.nmse.mean()},
                                {"prediction", matrix_json(predicted[0])},
                                {"hmmi_max_iterations_used", hmmi_iterations},
                                {"hmmi_log_likelihoods", reports[0].log_likelihoods}};
      const std::string label = name == "rhmm" ? "R-HMM" : name == "lms" ? "LMS-HMM" : "HMMI";
      table += fmt::format("| {} | {} | {:.4f} | {:.4f} | {:.4f} | {:.4f} | {:.4f} | {:.4f} | {:.3f} |\n", the_case.name,
                           label, e.pooled.correlation(0), e.pooled.correlation(1), e.pooled.correlation.mean(),
                           e.pooled.nmse(0), e.pooled.nmse(1), e.pooled.nmse.mean(), rough);
      if (output.json) {
        std::printf("%s\n", nlohmann::json({{"case", the_case.name}, {"method", name},
                                            {"cc_mean", e.pooled.correlation.mean()}, {"nmse_mean", e.pooled.nmse.mean()}})
                                .dump()
                                .c_str());
      }
    }
    report["ratios"][the_case.name] = entry;
  }
  if (!output.json) std::printf("\n%s", table.c_str());
  if (!o.out.empty()) {
    std::filesystem::create_directories(o.out);
    io::write_file_atomically(std::filesystem::path(o.out) / "synthetic.json", report.dump());
    io::write_file_atomically(std::filesystem::path(o.out) / "table.md", table);
    if (!output.quiet && !output.json) std::printf("\nsynthetic: wrote %s/synthetic.json and %s/table.md\n", o.out.c_str(), o.out.c_str());
  }
}

}  // namespace

void add_synthetic_command(CLI::App& app, const Output& output) {
  auto o = std::make_shared<SyntheticExperiment>();
  CLI::App* c = app.add_subcommand("synthetic", "The paper's synthetic experiment: circles (audio) to figure eight (video)");
  c->add_option("--out", o->out, "Folder for synthetic.json (numbers for the figures) and table.md");
  c->add_option("--states", o->states, "HMM states (paper: 8)");
  c->add_option("--train-sequences", o->train_sequences, "Training sequences per ratio");
  c->add_option("--test-sequences", o->test_sequences, "Test sequences per ratio");
  c->add_option("--length", o->length, "Frames per sequence");
  c->add_option("--noise", o->noise, "Standard deviation of the noise on both streams");
  c->add_option("--seed", o->seed, "Seed of the data and the k-means initialisation");
  c->add_option("--threads", o->threads, "Worker threads (0: all cores)");
  c->callback([o, &output] { run_synthetic(*o, output); });
}

}  // namespace avmap::apps
