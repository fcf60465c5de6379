// Articulatory / facial motion readers. Every reader returns positions in
// millimetres at the corpus's own rate, one named channel per column;
// missing samples are interpolated (or the file rejected), never kept as
// 1000000 or NaN.
//
//   STEM-E2VA  MATLAB v5, one variable: frames × 42 at 250 Hz, sensors
//              UL LL LC RC TR TM TT (upper/lower lip, left/right lip corner,
//              tongue root/middle/tip), columns <S>_x <S>_y <S>_z <S>_phi
//              <S>_theta <S>_rms (data README).
//   MVIEW      Haskins MATLAB v5 struct array (NAME, SRATE, SIGNAL); sensors
//              TR TB TT UL LL ML JAW JAWL at 100 Hz, channels <S>_x … <S>_5
//              (6 columns each), plus the AUDIO signal.
//   MOCHA-TIMIT ASCII EMA (time, flag, 20 values) at 500 Hz; channels
//              LI UL LL TT TB TD V UI BN × {x, y} (LI = lower incisor = jaw),
//              in 1/100 mm on disk (column order of MOCHAread.m).
//   XRMB       .txy: time (µs) and x, y of UL LL T1 T2 T3 T4 MNI MNM in
//              micrometres at 145.6 Hz; 1000000 marks a missing value.
//   CSV        a header of channel names, then one frame per line; the rate
//              is given by the caller.
#pragma once

#include "avmap/io/audio.hpp"
#include "avmap/kernels/linalg.hpp"

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::io {

struct Motion {
  RowMatrix samples;                  // frames × channels
  double rate = 0.0;                  // Hz
  std::vector<std::string> channels;  // column names
  Eigen::Index interpolated = 0;      // samples fill_missing interpolated (missing in the file)
  double seconds() const noexcept { return rate > 0 ? double(samples.rows()) / rate : 0.0; }
  // Index of a channel; throws avmap::Error naming `where` if absent.
  Eigen::Index channel(std::string_view name, std::string_view where) const;
};

Motion read_stem_e2va(const std::filesystem::path& path);
Motion read_mview(const std::filesystem::path& path, Audio* audio = nullptr);
Motion read_mocha_ema(const std::filesystem::path& path);
Motion read_xrmb(const std::filesystem::path& path);
Motion read_marker_csv(const std::filesystem::path& path, double rate);

// Linearly interpolates NaN samples per channel (held at the ends). Throws
// avmap::Error naming `where` if a channel is missing in more than
// max_missing of its samples.
void fill_missing(Motion& motion, std::string_view where, double max_missing = 0.5);

// Linear interpolation of every channel at times k / rate, k < frames
// (clamped to the last sample).
Motion resample_motion(const Motion& motion, double rate, Eigen::Index frames);

}  // namespace avmap::io
