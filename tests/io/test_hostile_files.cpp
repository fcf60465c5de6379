// Crafted files against the readers (issue 10, D1–D12): every one is refused
// with an avmap::Error naming the file and what is wrong, before anything is
// allocated that the file does not hold. The inputs are generated here.
#include "avmap/hmm/sequences.hpp"
#include "avmap/io/audio.hpp"
#include "avmap/io/files.hpp"
#include "avmap/io/model_file.hpp"
#include "avmap/io/motion.hpp"
#include "avmap/io/npy.hpp"
#include "avmap/io/sequences_file.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>
#include <sndfile.h>
#include <zip.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <limits>

using namespace avmap;

namespace {

void put32(std::string& s, std::uint32_t v) { s.append(reinterpret_cast<const char*>(&v), 4); }
void pad8(std::string& s) { s.append((8 - s.size() % 8) % 8, '\0'); }

// A MAT v5 double matrix `rows` × `cols` named `name` whose data element holds
// `data_rows` rows (a lie when they differ), optionally zlib-compressed.
std::string mat_file(const std::string& name, std::int32_t rows, std::int32_t cols, std::int32_t data_rows, bool compressed) {
  std::string matrix;
  put32(matrix, 6), put32(matrix, 8), put32(matrix, 6), put32(matrix, 0);  // flags: double class
  put32(matrix, 5), put32(matrix, 8), put32(matrix, std::uint32_t(rows)), put32(matrix, std::uint32_t(cols));
  put32(matrix, 1), put32(matrix, std::uint32_t(name.size())), matrix += name, pad8(matrix);
  put32(matrix, 9), put32(matrix, std::uint32_t(8 * data_rows * cols));
  for (std::int32_t i = 0; i < data_rows * cols; ++i) {
    const double v = 10.0 + 0.01 * i;
    matrix.append(reinterpret_cast<const char*>(&v), 8);
  }
  std::string element;
  put32(element, 14), put32(element, std::uint32_t(matrix.size())), element += matrix;
  std::string file(116, ' ');
  std::memcpy(file.data(), "MATLAB 5.0 MAT-file, crafted by avmap's tests", 45);
  file.append(8, '\0');
  file += char(0), file += char(1), file += "IM";
  if (!compressed) return file + element;
  uLongf size = compressBound(uLong(element.size()));
  std::string z(size, '\0');
  compress2(reinterpret_cast<Bytef*>(z.data()), &size, reinterpret_cast<const Bytef*>(element.data()), uLong(element.size()), 6);
  z.resize(size);
  put32(file, 15), put32(file, std::uint32_t(z.size()));
  return file + z;
}

// Replaces the compressed element of a MAT file with `z`, keeping its length field consistent.
std::string with_stream(std::string file, const std::string& z) {
  file.resize(128);
  put32(file, 15), put32(file, std::uint32_t(z.size()));
  return file + z;
}

std::string npy(std::string_view descr, std::string_view shape, std::size_t payload) {
  std::string dict = fmt::format("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", descr, shape);
  dict.append((64 - (10 + dict.size() + 1) % 64) % 64, ' ');
  dict += '\n';
  std::string out = "\x93NUMPY";
  out += char(1), out += char(0), out += char(dict.size() & 0xff), out += char(dict.size() >> 8);
  return out + dict + std::string(payload, '\0');
}

}  // namespace

TEST_CASE("D1: sequence lengths whose sum overflows are refused", "[io][hostile]") {
  const std::int64_t huge = std::numeric_limits<std::int64_t>::max();
  CHECK_THROWS_WITH(hmm::SequenceSet(RowMatrix::Zero(200, 2), {huge, huge, 202}, "x.npz"),
                    Catch::Contains("x.npz: sequence 0 has length 9223372036854775807, but only 200 of the data's 200 frames"));
  const auto dir = test::temp_dir("hostile");
  std::vector<double> x(400, 0.5);
  std::vector<std::int64_t> lengths = {huge, huge, 202};
  io::write_npz(dir / "d1.npz", {{"X", io::format_npy(x.data(), {200, 2})}, {"lengths", io::format_npy(lengths.data(), {3})}});
  CHECK_THROWS_WITH(io::load_sequences(dir / "d1.npz"), Catch::Contains("d1.npz [lengths]: length 9223372036854775807 is not a positive integer of at most 2^53"));
}

TEST_CASE("D2: audio that resamples to nothing, or at an absurd rate, is refused, not crashed on", "[io][hostile]") {
  const auto dir = test::temp_dir("hostile");
  SF_INFO info{};
  info.samplerate = 48000, info.channels = 1, info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
  SNDFILE* f = sf_open((dir / "one.wav").c_str(), SFM_WRITE, &info);
  REQUIRE(f);
  const double one = 0.5;
  sf_writef_double(f, &one, 1);
  sf_close(f);
  CHECK(io::read_audio(dir / "one.wav", 16000.0).samples.empty());  // round(1/3) = 0 samples, no soxr call
  CHECK(io::resample(std::vector<double>{}, 48000.0, 16000.0).empty());
  // A WAV header claiming 2^31 − 1 Hz.
  std::string wav = io::read_file(dir / "one.wav");
  const std::uint32_t rate = 2147483647u, bytes = rate * 2;
  std::memcpy(wav.data() + 24, &rate, 4);
  std::memcpy(wav.data() + 28, &bytes, 4);
  io::write_file_atomically(dir / "rate.wav", wav);
  CHECK_THROWS_WITH(io::read_audio(dir / "rate.wav"), Catch::Contains("rate.wav: sample rate 2147483647 Hz is outside"));
}

TEST_CASE("D3, D4: a MAT file with a corrupt or cut zlib stream, or dims beyond its data, is refused", "[io][hostile]") {
  const auto dir = test::temp_dir("hostile");
  const std::string name = "CXYFIA01";
  // Sound files, plain and compressed, read back exactly.
  for (bool compressed : {false, true}) {
    io::write_file_atomically(dir / "good.mat", mat_file(name, 30, 42, 30, compressed));
    const io::Motion m = io::read_stem_e2va(dir / "good.mat");
    CHECK(m.samples.rows() == 30);
    CHECK(m.samples(0, 0) == Approx(10.0));
    CHECK(m.samples(29, 41) == Approx(10.0 + 0.01 * (41 * 30 + 29)));  // MATLAB is column-major
  }
  const std::string sound = mat_file(name, 30, 42, 30, true);
  const std::string z = sound.substr(136);
  // Cut short (the lengths kept consistent): the variable does not fit in what inflates.
  io::write_file_atomically(dir / "cut.mat", with_stream(sound, z.substr(0, z.size() / 2)));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "cut.mat"), Catch::Contains("cut.mat: truncated"));
  // Corrupt: a byte of the deflate stream flipped.
  std::string bad = z;
  bad[bad.size() / 3] = char(bad[bad.size() / 3] ^ 0x5a);
  bad[bad.size() / 3 + 1] = char(bad[bad.size() / 3 + 1] ^ 0xa5);
  io::write_file_atomically(dir / "corrupt.mat", with_stream(sound, bad));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "corrupt.mat"), Catch::Contains("corrupt.mat: "));
  // Without zlib's end marker (the last 4 bytes, its checksum), but whole: read, as MATLAB does.
  io::write_file_atomically(dir / "unterminated.mat", with_stream(sound, z.substr(0, z.size() - 4)));
  CHECK(io::read_stem_e2va(dir / "unterminated.mat").samples.rows() == 30);
  // D4: dims claim twice the rows the data hold.
  for (bool compressed : {false, true}) {
    io::write_file_atomically(dir / "dims.mat", mat_file(name, 60, 42, 30, compressed));
    CHECK_THROWS_WITH(io::read_stem_e2va(dir / "dims.mat"),
                      Catch::Contains("dims.mat: an array's dimensions claim 2520 elements, but its real part holds 1260"));
  }
}

namespace {

// A MAT v5 file of the header and `elements` as given.
std::string mat_of(const std::string& elements) {
  std::string file(116, ' ');
  std::memcpy(file.data(), "MATLAB 5.0 MAT-file, crafted by avmap's tests", 45);
  file.append(8, '\0');
  file += char(0), file += char(1), file += "IM";
  return file + elements;
}

std::string array_element(const std::string& body) {
  std::string e;
  put32(e, 14), put32(e, std::uint32_t(body.size()));
  return e + body;
}

}  // namespace

TEST_CASE("D3b: MAT elements that matio would read at other bytes than avmap's check are refused", "[io][hostile]") {
  const auto dir = test::temp_dir("hostile");
  // A 1 × 1 struct `s` with one field `a` holding the double 1. MATLAB writes
  // the field-name length as a small element: matio reads it only so.
  auto struct_file = [](bool small_length, std::uint32_t after_width) {
    std::string field;
    put32(field, 6), put32(field, 8), put32(field, 6), put32(field, 0);
    put32(field, 5), put32(field, 8), put32(field, 1), put32(field, 1);
    put32(field, 1), put32(field, 0);
    put32(field, 9), put32(field, 8);
    const double one = 1.0;
    field.append(reinterpret_cast<const char*>(&one), 8);
    std::string body;
    put32(body, 6), put32(body, 8), put32(body, 2), put32(body, 0);
    put32(body, 5), put32(body, 8), put32(body, 1), put32(body, 1);
    put32(body, 0x00010001), body += "s", body.append(3, '\0');
    if (small_length) put32(body, 0x00040005), put32(body, 1);
    else put32(body, 5), put32(body, 4), put32(body, 1), put32(body, after_width);
    put32(body, 1), put32(body, 1), body += "a", body.append(7, '\0');
    return mat_of(array_element(body + array_element(field)));
  };
  io::write_file_atomically(dir / "struct.mat", struct_file(true, 0));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "struct.mat"), Catch::Contains("struct.mat: variable 's' is not a double matrix"));
  // The length in a full element: matio would take its padding word for the
  // length of the names (and 3 × 2^30 fields from it), the fuzzer's finding.
  io::write_file_atomically(dir / "length.mat", struct_file(false, 0xC000000C));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "length.mat"), Catch::Contains("length.mat: a struct has a malformed field-name length"));
  // An empty array at the top level, then a data element that is no array.
  std::string flags;
  put32(flags, 6), put32(flags, 8), put32(flags, 6), put32(flags, 0);
  io::write_file_atomically(dir / "empty.mat", mat_of(array_element("") + flags));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "empty.mat"), Catch::Contains("empty.mat: the file is an empty array element"));
  io::write_file_atomically(dir / "loose.mat", mat_of(flags));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "loose.mat"),
                    Catch::Contains("loose.mat: the data element at byte 128 is of type 6, not an array or a compressed array"));
  // An array whose length is not a multiple of 8 (matio steps by it unpadded).
  std::string body = struct_file(true, 0).substr(136);
  body.append(4, '\0');
  io::write_file_atomically(dir / "unpadded.mat", mat_of(array_element(body)));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "unpadded.mat"), Catch::Contains("unpadded.mat: an array element of"));
}

TEST_CASE("D5: .npz members that claim more than the file holds, and zip bombs, are refused before allocating", "[io][hostile]") {
  const auto dir = test::temp_dir("hostile");
  // A stored member whose size fields claim 3 GiB.
  std::vector<double> x(64, 1.0);
  io::write_npz(dir / "small.npz", {{"X", io::format_npy(x.data(), {32, 2})}});
  std::string zip = io::read_file(dir / "small.npz");
  const std::uint32_t claim = 3u << 30;
  for (std::size_t at = 0; at + 4 <= zip.size(); ++at) {
    std::uint32_t sig;
    std::memcpy(&sig, zip.data() + at, 4);
    if (sig == 0x04034b50) std::memcpy(zip.data() + at + 22, &claim, 4);  // local header: uncompressed size
    if (sig == 0x02014b50) std::memcpy(zip.data() + at + 24, &claim, 4);  // central directory: uncompressed size
  }
  io::write_file_atomically(dir / "claims.npz", zip);
  CHECK_THROWS_WITH(io::read_npz(dir / "claims.npz"), Catch::Contains("claims.npz: "));
  // A deflated member of 64 MiB of zeros (≈64 KiB compressed): beyond 64× its size.
  {
    int code = 0;
    zip_t* archive = zip_open((dir / "bomb.npz").c_str(), ZIP_CREATE | ZIP_TRUNCATE, &code);
    REQUIRE(archive);
    static const std::string zeros = npy("<f8", "(8388608,)", std::size_t(8388608) * 8);
    zip_source_t* source = zip_source_buffer(archive, zeros.data(), zeros.size(), 0);
    const zip_int64_t index = zip_file_add(archive, "X.npy", source, ZIP_FL_OVERWRITE);
    REQUIRE(index >= 0);
    zip_set_file_compression(archive, zip_uint64_t(index), ZIP_CM_DEFLATE, 9);
    REQUIRE(zip_close(archive) == 0);
  }
  CHECK(std::filesystem::file_size(dir / "bomb.npz") < 1u << 20);
  CHECK_THROWS_WITH(io::read_npz(dir / "bomb.npz"),
                    Catch::Contains("bomb.npz: member 'X.npy' claims 67108992 bytes, more than a sound compressed member can hold"));
}

TEST_CASE("D8: .npy dtypes and shapes that cannot be are refused with the file named", "[io][hostile]") {
  CHECK_THROWS_WITH(io::parse_npy(npy("<fX", "(2,)", 16), "a.npy"), Catch::Contains("a.npy: unsupported dtype '<fX'"));
  CHECK_THROWS_WITH(io::parse_npy(npy("<f", "(2,)", 16), "a.npy"), Catch::Contains("a.npy: unsupported dtype '<f'"));
  CHECK_THROWS_WITH(io::parse_npy(npy("<f8", "(274177, 67280421310721)", 16), "b.npy"),
                    Catch::Contains("b.npy: shape (274177, 67280421310721) of '<f8' claims more elements than can be addressed"));
  CHECK_THROWS_WITH(io::parse_npy(npy("<f8", "(2305843009213693952, 1)", 16), "c.npy"),
                    Catch::Contains("c.npy: shape (2305843009213693952, 1) of '<f8' claims more elements than can be addressed"));
  CHECK_THROWS_WITH(io::parse_npy(npy("<f8", "(99999999999999999999,)", 16), "d.npy"), Catch::Contains("d.npy: a dimension"));
  CHECK_THROWS_WITH(io::parse_npy(npy("<f8", "(1000000, 8)", 16), "e.npy"), Catch::Contains("e.npy: truncated: 16 bytes"));
  // A model header claiming 65536 × 65536 components allocates nothing: its members do not have that shape.
  hmm::GmmHmm model = hmm::make_model(2, 1, 2, hmm::CovarianceType::diagonal, hmm::Topology::ergodic);
  model.variances.setOnes();
  io::NpzMembers members;
  io::add_model_members(members, model);
  members[0].second = io::format_npy_bytes(
      R"({"format": "avmap-gmm-hmm", "version": 1, "states": 65536, "mixtures": 65536, "dim": 2, "covariance": "diag", "topology": "ergodic"})");
  const auto dir = test::temp_dir("hostile");
  io::write_npz(dir / "claims_model.npz", members);
  CHECK_THROWS_WITH(io::load_model(dir / "claims_model.npz"), Catch::Contains("claims_model.npz: model member 'log_initial' has shape"));
}

TEST_CASE("D9: lengths out of range in a text file are refused, not converted", "[io][hostile]") {
  const auto dir = test::temp_dir("hostile");
  io::write_file_atomically(dir / "x.csv", "1,2\n3,4\n");
  for (const char* text : {"1e19", "1e300", "9223372036854775807", "-3", "0.5", "nan"}) {
    INFO(text);
    io::write_file_atomically(dir / "lengths.txt", std::string(text) + "\n");
    CHECK_THROWS_WITH(io::load_sequences(dir / "x.csv", dir / "lengths.txt"), Catch::Contains("lengths.txt: length"));
  }
}

TEST_CASE("D10: NaN and infinite samples in a float WAV are refused", "[io][hostile]") {
  const auto dir = test::temp_dir("hostile");
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    SF_INFO info{};
    info.samplerate = 16000, info.channels = 1, info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
    SNDFILE* f = sf_open((dir / "nan.wav").c_str(), SFM_WRITE, &info);
    REQUIRE(f);
    std::vector<double> samples(1600, 0.1);
    samples[800] = bad;
    sf_command(f, SFC_SET_NORM_DOUBLE, nullptr, SF_FALSE);
    sf_writef_double(f, samples.data(), sf_count_t(samples.size()));
    sf_close(f);
    CHECK_THROWS_WITH(io::read_audio(dir / "nan.wav"), Catch::Contains("nan.wav: sample 800 (0.050 s) is NaN or infinite"));
  }
}

TEST_CASE("D12: the temporary file of a killed write is removed by the next write to that destination", "[io][hostile]") {
  const auto dir = test::temp_dir("hostile_atomic");
  // pid_max is at most 2^22 on Linux: this writer cannot be alive. The parent process is.
  const auto stale = dir / ".out.csv.tmp-4194305-deadbeef";
  const auto live = dir / fmt::format(".out.csv.tmp-{}-cafe", ::getppid());
  const auto other = dir / ".other.csv.tmp-4194305-deadbeef";
  for (const auto& p : {stale, live, other}) io::write_file_atomically(p, "partial");
  io::write_file_atomically(dir / "out.csv", "whole");
  CHECK_FALSE(std::filesystem::exists(stale));
  CHECK(std::filesystem::exists(live));   // its writer may still be writing
  CHECK(std::filesystem::exists(other));  // another destination's
  CHECK(io::read_file(dir / "out.csv") == "whole");
}
