// Observation sequences on disk, in the layout of hmmlearn's fit(X, lengths):
// all frames one after the other (T_total × d) plus the sequence lengths.
//
// Accepted data files:
//   .npz   members "X" (T_total, d) and optionally "lengths" (S,) integers;
//   .npy   a (T_total, d) or (T_total,) array;
//   other  text: one frame per line, values separated by commas, semicolons
//          or white space; '#' starts a comment (a comment-only line is
//          skipped); an optional header line; a blank line ends a sequence.
// A separate lengths file (.npy of integers, or text of integers) overrides
// lengths found in the data file. Without any lengths, the data is one
// sequence (or, for text, its blank-line-separated blocks).
#pragma once

#include "avmap/hmm/sequences.hpp"

#include <filesystem>
#include <optional>

namespace avmap::io {

hmm::SequenceSet load_sequences(const std::filesystem::path& data,
                                const std::optional<std::filesystem::path>& lengths = std::nullopt);

// Writes X and lengths as an .npz (atomically).
void save_sequences(const std::filesystem::path& path, const hmm::SequenceSet& data);

}  // namespace avmap::io
