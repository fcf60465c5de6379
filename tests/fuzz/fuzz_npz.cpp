// .npz archives (libzip), and every avmap file format built on them: GMM-HMM
// models, mappers, transforms and audio-visual bundles.
#include "avmap/io/mapper_file.hpp"
#include "avmap/io/model_file.hpp"
#include "avmap/io/npy.hpp"
#include "avmap/io/sequences_file.hpp"
#include "avmap/io/transform_file.hpp"
#include "avmap/pipeline/av_model_file.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace avmap;
  const auto path = fuzz::as_file(data, size, ".npz");
  fuzz::refuse_only_with_error([&] {
    const auto arrays = io::read_npz(path);
    fuzz::refuse_only_with_error([&] { io::model_from_members(arrays, "", "fuzz.npz"); });
    fuzz::refuse_only_with_error([&] { io::model_from_members(arrays, "joint/", "fuzz.npz"); });
    fuzz::refuse_only_with_error([&] { io::mapper_from_members(arrays, "fuzz.npz"); });
    fuzz::refuse_only_with_error([&] { io::normalizer_from(arrays, "audio/", "fuzz.npz"); });
    fuzz::refuse_only_with_error([&] { io::lda_from(arrays, "audio/", "fuzz.npz"); });
    fuzz::refuse_only_with_error([&] { io::pca_from(arrays, "visual/", "fuzz.npz"); });
  });
  fuzz::refuse_only_with_error([&] { pipeline::load_av_model(path); });
  // As a sequences file: X by rows (a seek into a stored member) or whole, the lengths member alone.
  fuzz::refuse_only_with_error([&] { io::load_sequences(path); });
  fuzz::refuse_only_with_error([&] {
    const io::SequencesFile file(path);
    file.read(file.size() - 1, file.size());
  });
  return 0;
}
