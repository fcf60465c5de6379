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
#include "avmap/io/npy.hpp"

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace avmap::io {

hmm::SequenceSet load_sequences(const std::filesystem::path& data,
                                const std::optional<std::filesystem::path>& lengths = std::nullopt);

// A sequences file read a part at a time, for processes that each hold their
// share of a set larger than one's memory. Opening it reads the lengths and
// the shape, not the frames, from a .npy or an .npz whose X is stored (as
// avmap and np.savez write it) in C order; read() then reads only the rows
// of the sequences asked for, by a seek (NpyRows). Any other file (text, a
// compressed or Fortran-order X) is read whole when opened and held, and
// read() gives its part: the same result, without the saving.
class SequencesFile {
 public:
  SequencesFile(const std::filesystem::path& data, const std::optional<std::filesystem::path>& lengths = std::nullopt);
  SequencesFile(SequencesFile&&) noexcept;
  ~SequencesFile();

  const std::vector<Eigen::Index>& lengths() const noexcept { return lengths_; }
  Eigen::Index size() const noexcept { return Eigen::Index(lengths_.size()); }
  Eigen::Index dim() const noexcept { return dim_; }
  Eigen::Index total_frames() const noexcept { return frames_; }
  bool reads_rows() const noexcept { return rows_ != nullptr; }  // false: the file was read whole
  // Sequences [first, last) (checked as a SequenceSet is); first < last.
  hmm::SequenceSet read(Eigen::Index first, Eigen::Index last) const;
  // A process's share for training: every length, and the frames of sequences [first, last) (none when equal).
  hmm::SequenceShard shard(Eigen::Index first, Eigen::Index last) const;

 private:
  std::string name_;
  std::vector<Eigen::Index> lengths_;
  std::vector<Eigen::Index> offsets_;  // first frame of each sequence
  Eigen::Index dim_ = 0, frames_ = 0;
  std::unique_ptr<NpyRows> rows_;  // or:
  hmm::SequenceSet whole_;
};

// Writes X and lengths as an .npz (atomically).
void save_sequences(const std::filesystem::path& path, const hmm::SequenceSet& data);

}  // namespace avmap::io
