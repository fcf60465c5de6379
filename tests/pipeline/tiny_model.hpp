// The small bundle the pipeline tests train on the tiny corpus (tiny_corpus.hpp): 3 states, a 4-dim
// LDA on 8 codewords, 3 PCA components.
#pragma once

#include "avmap/pipeline/av_model.hpp"

#include <string>

namespace avmap::test {

inline pipeline::AvModelOptions tiny_model_options(const std::string& features, hmm::MappingMethod method) {
  pipeline::AvModelOptions o;
  o.features = features;
  o.mapper.method = method;
  o.mapper.states = 3;
  o.lda_dims = 4;
  o.lda_codewords = 8;
  o.pca_components = 3;
  return o;
}

}  // namespace avmap::test
