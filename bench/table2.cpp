// The Table II driver (Fu et al. 2005): training time of LMS-HMM (and R-HMM)
// for (N, M) ∈ {(5,1), (12,2), (24,4), (48,8)} with LDA and LPC features, and
// synthesis time of the three mappers on 15 test sentences, on
//   paper  the paper's data size: 240 training and 15 test sentences of 180
//          frames, cut from the real STEM-E2VA recordings joined end to end
//          (both speakers, every split);
//   stem   one speaker's STEM-E2VA training split, synthesis of its first 15
//          test utterances.
// Training runs to convergence (relative change 1e-4, as `avmap train`) or
// 100 iterations, on 1 thread and on all cores; synthesis on 1 thread.
// Each timing is the median of --repetitions runs (a training over a minute
// runs once). Writes JSON.
//   table2 --stem-e2va DIR [--cache DIR] [--repetitions 3] -o table2.json
#include "avmap/pipeline/av_model.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/info.h>

#include <algorithm>
#include <array>
#include <utility>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <thread>

using namespace avmap;

namespace {

using Streams = std::vector<pipeline::UtteranceStreams>;

// Every matrix of an utterance's streams, in a fixed order.
template <class U>
auto matrices(U& u) {
  return std::array{&u.audio.pp, &u.audio.lpc, &u.audio.lsf, &u.audio.mfcc, &u.audio.pcbf, &u.visual, &u.articulators};
}

// `count` sentences of `length` frames cut from the utterances joined end to
// end, in corpus order (the corpus holds ≈46,000 frames: 256 such sentences).
Streams paper_sized(const Streams& all, std::size_t count, Eigen::Index length) {
  Eigen::Index total = 0;
  for (const auto& u : all) total += u.visual.rows();
  if (total < Eigen::Index(count) * length)
    fail("table2: the corpus holds {} frames, {} sentences of {} need {}", total, count, length, Eigen::Index(count) * length);
  pipeline::UtteranceStreams joined{"corpus", "", {}, {}, {}};
  const auto into = matrices(joined);
  for (std::size_t k = 0; k < into.size(); ++k) {
    into[k]->resize(total, matrices(all.front())[k]->cols());
    Eigen::Index at = 0;
    for (const auto& u : all) {
      const RowMatrix& part = *matrices(u)[k];
      into[k]->middleRows(at, part.rows()) = part;
      at += part.rows();
    }
  }
  Streams out(count);
  for (std::size_t i = 0; i < count; ++i) {
    out[i].id = "corpus#" + std::to_string(i);
    const auto from = matrices(std::as_const(joined));
    const auto to = matrices(out[i]);
    for (std::size_t k = 0; k < to.size(); ++k) *to[k] = from[k]->middleRows(Eigen::Index(i) * length, length);
  }
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

struct Case {
  std::string name;
  pipeline::Dataset train;
  Streams test;
};

nlohmann::json run_case(const Case& c, const pipeline::Corpus& corpus, const pipeline::DatasetOptions& data, int repetitions,
                        const std::vector<int>& thread_counts) {
  Eigen::Index train_frames = 0, test_frames = 0;
  for (const auto& u : c.train.utterances) train_frames += u.visual.rows();
  for (const auto& u : c.test) test_frames += u.visual.rows();
  nlohmann::json out = {{"name", c.name}, {"train_sentences", c.train.utterances.size()}, {"train_frames", train_frames},
                        {"test_sentences", c.test.size()}, {"test_frames", test_frames}, {"rows", nlohmann::json::array()}};
  const std::pair<int, int> sizes[] = {{5, 1}, {12, 2}, {24, 4}, {48, 8}};
  for (const std::string features : {"lda", "lpc"}) {
    for (const auto& [n, m] : sizes) {
      nlohmann::json row = {{"features", features}, {"N", n}, {"M", m}};
      pipeline::AvModelOptions o;
      o.features = features;
      o.mapper.states = n;
      o.mapper.mixtures = m;
      o.mapper.training.max_iterations = 100;
      o.mapper.training.tolerance = 1e-4;
      pipeline::AvModel lms, rhmm;
      for (const auto method : {hmm::MappingMethod::lms, hmm::MappingMethod::rhmm}) {
        o.mapper.method = method;
        const std::string label(hmm::to_string(method));
        for (int threads : thread_counts) {
          o.mapper.training.threads = threads;
          std::vector<double> times;
          hmm::TrainingReport report;
          // Trainings over a minute run once (they are deterministic; only the time would vary).
          for (int r = 0; r < repetitions && (times.empty() || times.front() < 60.0); ++r) {
            const auto start = std::chrono::steady_clock::now();
            pipeline::AvModel model = pipeline::train_av_model(c.train, corpus, data, o, {}, &report);
            times.push_back(seconds_since(start));
            (method == hmm::MappingMethod::lms ? lms : rhmm) = std::move(model);
          }
          double per_iteration = 0.0;
          for (const auto& it : report.iterations) per_iteration += it.seconds;
          per_iteration /= double(std::max<std::size_t>(1, report.iterations.size()));
          row["train"][label][std::to_string(threads)] = {{"seconds", median(times)}, {"iterations", report.iterations.size()},
                                                           {"converged", report.converged}, {"seconds_per_iteration", per_iteration},
                                                           {"runs", times.size()}};
          std::printf("%s %s N=%d M=%d %s train, %d thread(s): %.3f s, %zu iterations\n", c.name.c_str(), features.c_str(), n, m,
                      label.c_str(), threads, median(times), report.iterations.size());
          std::fflush(stdout);
        }
      }
      // Synthesis of the test sentences, one thread, one sentence after another.
      pipeline::AvModel hmmi = lms;
      hmmi.mapper.method = hmm::MappingMethod::hmmi;
      for (const auto& [label, model] : {std::pair{"rhmm", &rhmm}, std::pair{"lms", &lms}, std::pair{"hmmi", &hmmi}}) {
        std::vector<double> times;
        double iterations = 0.0;
        for (int r = 0; r < repetitions; ++r) {
          iterations = 0.0;
          const auto start = std::chrono::steady_clock::now();
          for (const auto& u : c.test) {
            hmm::SynthesisReport report;
            model->predict(u.audio, &report);
            iterations += report.hmmi_iterations;
          }
          times.push_back(seconds_since(start));
        }
        row["synthesis"][label] = {{"seconds", median(times)}, {"hmmi_iterations_per_sentence", iterations / double(c.test.size())}};
      }
      row["synthesis"]["hmmi_fine_tuning"] = {{"seconds", row["synthesis"]["hmmi"]["seconds"].get<double>() -
                                                               row["synthesis"]["lms"]["seconds"].get<double>()}};
      std::printf("%s %s N=%d M=%d synthesis: R-HMM %.3f s, LMS-HMM %.3f s, HMMI %.3f s\n", c.name.c_str(), features.c_str(), n, m,
                  row["synthesis"]["rhmm"]["seconds"].get<double>(), row["synthesis"]["lms"]["seconds"].get<double>(),
                  row["synthesis"]["hmmi"]["seconds"].get<double>());
      out["rows"].push_back(row);
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Table II of Fu et al. 2005: training and synthesis times on real features"};
  std::string stem, cache, out, speaker = "CXYF";
  int repetitions = 3;
  std::vector<std::string> cases = {"paper", "stem"};
  app.add_option("--stem-e2va", stem, "STEM-E2VA folder")->required();
  app.add_option("--cache", cache, "Feature cache folder");
  app.add_option("--speaker", speaker, "Speaker of the 'stem' case");
  app.add_option("--repetitions", repetitions, "Runs per timing (median)")->check(CLI::PositiveNumber);
  app.add_option("--cases", cases, "paper,stem")->delimiter(',');
  app.add_option("-o,--output", out, "JSON file")->required();
  CLI11_PARSE(app, argc, argv);
  try {
    const pipeline::Corpus corpus = pipeline::stem_e2va(stem);
    pipeline::DatasetOptions data;
    data.cache = cache;
    const int cores = tbb::info::default_concurrency();
    std::vector<int> thread_counts = {1};
    if (cores > 1) thread_counts.push_back(cores);
    nlohmann::json result = {{"machine", {{"cpu", cpu_model()}, {"cores", cores}}}, {"repetitions", repetitions}, {"cases", nlohmann::json::array()}};
    for (const auto& name : cases) {
      Case c;
      c.name = name;
      if (name == "paper") {
        std::vector<pipeline::Utterance> all;
        for (const auto& u : corpus.utterances) all.push_back(u);
        const Streams sentences = paper_sized(pipeline::load_dataset(corpus, all, data, "table2").utterances, 255, 180);
        c.train.utterances.assign(sentences.begin(), sentences.begin() + 240);
        c.test.assign(sentences.begin() + 240, sentences.end());
      } else if (name == "stem") {
        c.train = pipeline::load_dataset(corpus, corpus.select("train", {speaker}), data, "table2");
        Streams test = pipeline::load_dataset(corpus, corpus.select("test", {speaker}), data, "table2").utterances;
        c.test.assign(test.begin(), test.begin() + std::min<std::ptrdiff_t>(15, std::ptrdiff_t(test.size())));
        c.name = "stem-" + speaker;
      } else {
        fail("table2: unknown case '{}' (paper | stem)", name);
      }
      result["cases"].push_back(run_case(c, corpus, data, repetitions, thread_counts));
    }
    io::write_file_atomically(out, result.dump(1));
    std::printf("table2: wrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "table2: %s\n", e.what());
    return 1;
  }
  return 0;
}
