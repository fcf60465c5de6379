// Corpus selection flags shared by the commands that read a corpus split.
#pragma once

#include "avmap/pipeline/dataset.hpp"
#include "avmap/kernels/error.hpp"

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace avmap::apps {

struct CorpusOptions {
  std::string stem, manifest, speaker, split;
  std::string cache;
  int threads = 0;

  pipeline::Corpus corpus() const {
    if (!manifest.empty()) return pipeline::load_manifest(manifest);
    if (!stem.empty()) return pipeline::stem_e2va(stem);
    fail("give --stem-e2va DIR or --manifest FILE");
  }
  std::vector<pipeline::Utterance> utterances(const pipeline::Corpus& c) const {
    auto u = c.select(split, speaker);
    if (u.empty()) fail("{}: no utterances in split '{}'{}", c.name, split, speaker.empty() ? "" : " for speaker " + speaker);
    return u;
  }
  pipeline::DatasetOptions dataset() const {
    pipeline::DatasetOptions d;
    d.cache = cache;
    d.threads = threads;
    return d;
  }
};

inline void add_corpus_options(CLI::App* c, CorpusOptions& o, const std::string& default_split, bool with_split = true) {
  o.split = default_split;
  c->add_option("--stem-e2va", o.stem, "STEM-E2VA folder (wavfiles/, matfiles/)");
  c->add_option("--manifest", o.manifest, "Corpus manifest (JSON)");
  if (with_split) {
    c->add_option("--speaker", o.speaker, "Only this speaker's utterances");
    c->add_option("--split", o.split, "Split to use");
  }
  c->add_option("--cache", o.cache, "Feature cache folder");
  c->add_option("--threads", o.threads, "Worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
}

}  // namespace avmap::apps
