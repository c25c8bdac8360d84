// Tests of data/: file formats round-trip, bad inputs name their file and line or frame, writes are
// atomic, and the shared real data reads as documented.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "multimesh/data/closure_evidence.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/exchange.h"
#include "multimesh/data/frame_prefetcher.h"
#include "multimesh/data/io.h"
#include "multimesh/data/odometry_stats.h"
#include "multimesh/data/pose.h"
#include "multimesh/data/scratch_folder.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/data/tum_folders.h"
#include "multimesh/data/undistortion.h"
#include "shared_data.h"
#include "temp_dir.h"

namespace fs = std::filesystem;

namespace {

/// Each test's folder, removed at its end.
class TempDir : public mm::test::TempDir {
 public:
  TempDir() : mm::test::TempDir("data") {}
};

void write_text(const fs::path& file, const std::string& text) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  out << text;
}

std::size_t count_entries(const fs::path& dir) {
  return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir), {}));
}

/// Runs `f`, expects it to throw E, and returns the message (empty if it did not throw).
template <typename E, typename F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an exception";
  return {};
}

#define EXPECT_HAS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

/// Chunk `type` with `body`, its length and CRC-32 (PNG specification, section 5.3).
std::string png_chunk(const std::string& type, const std::string& body) {
  auto be32 = [](std::uint32_t v) {
    return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
  };
  std::uint32_t crc = 0xffffffffu;
  for (const char c : type + body) {
    crc ^= std::uint8_t(c);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return be32(std::uint32_t(body.size())) + type + body + be32(~crc);
}

/// A PNG built by hand, for the layouts OpenCV cannot write: `scanlines` (filter bytes included)
/// stored uncompressed in one zlib stream, `extra` chunks (PLTE) before it.
std::string hand_made_png(std::uint32_t width, std::uint32_t height, int bit_depth, int color_type,
                          int interlace, const std::string& scanlines,
                          const std::string& extra = "") {
  std::string ihdr;
  for (const std::uint32_t v : {width, height}) {
    ihdr += {char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
  }
  ihdr += {char(bit_depth), char(color_type), 0, 0, char(interlace)};
  // zlib header, one final stored block (length and its complement, little-endian), Adler-32.
  std::string zlib = {0x78, 0x01, 0x01};
  const std::uint16_t n = std::uint16_t(scanlines.size());
  zlib += {char(n & 0xff), char(n >> 8), char(~n & 0xff), char((~n >> 8) & 0xff)};
  zlib += scanlines;
  std::uint32_t a = 1, b = 0;
  for (const char c : scanlines) {
    a = (a + std::uint8_t(c)) % 65521;
    b = (b + a) % 65521;
  }
  const std::uint32_t adler = b << 16 | a;
  zlib += {char(adler >> 24), char(adler >> 16), char(adler >> 8), char(adler)};
  return std::string("\x89PNG\r\n\x1a\n", 8) + png_chunk("IHDR", ihdr) + extra +
         png_chunk("IDAT", zlib) + png_chunk("IEND", "");
}

/// Pixels of `depth` (read at depth_scale 1000) that are not raw_sample(u, v) millimetres.
template <typename RawSample>
std::size_t depth_samples_differing(const mm::DepthImage& depth, RawSample raw_sample) {
  std::size_t differing = 0;
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      differing += depth.at(u, v) != float(raw_sample(u, v)) * float(1.0 / 1000.0);
    }
  }
  return differing;
}

mm::Pose make_pose(double tx, double ty, double tz, const Eigen::Vector3d& axis, double angle) {
  mm::Pose p = mm::Pose::Identity();
  p.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(tx, ty, tz);
  return p;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Images

TEST(ImageIo, DepthRoundTripWithinOneStep) {
  TempDir dir;
  const double scale = 5000.0;
  mm::DepthImage depth(7, 5);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> metres(0.3f, 6.0f);
  for (float& d : depth.data) d = metres(rng);
  depth.at(0, 0) = 0.0f;  // "no measurement" must survive as exactly 0
  mm::write_depth_png(dir / "d.png", depth, scale);
  const mm::DepthImage back = mm::read_depth_png(dir / "d.png", scale);
  ASSERT_EQ(back.width, 7);
  ASSERT_EQ(back.height, 5);
  EXPECT_EQ(back.at(0, 0), 0.0f);
  for (std::size_t i = 0; i < depth.data.size(); ++i) {
    // Rounding to the nearest raw step loses at most half a step (1/scale); float adds ~1e-7.
    EXPECT_NEAR(back.data[i], depth.data[i], 0.5 / scale + 1e-6) << i;
  }
}

TEST(ImageIo, DepthClampsAndZeroesInvalid) {
  TempDir dir;
  mm::DepthImage depth(3, 1);
  depth.at(0, 0) = 100.0f;  // 100 m * 1000 > 65535: saturates instead of wrapping
  depth.at(1, 0) = -1.0f;   // negative: not a measurement
  depth.at(2, 0) = std::nanf("");
  mm::write_depth_png(dir / "d.png", depth, 1000.0);
  const mm::DepthImage back = mm::read_depth_png(dir / "d.png", 1000.0);
  EXPECT_FLOAT_EQ(back.at(0, 0), 65.535f);
  EXPECT_EQ(back.at(1, 0), 0.0f);
  EXPECT_EQ(back.at(2, 0), 0.0f);
}

TEST(ImageIo, ColorRoundTripExact) {
  TempDir dir;
  mm::ColorImage image(4, 3);
  for (std::size_t i = 0; i < image.data.size(); ++i) image.data[i] = std::uint8_t(i * 17 % 251);
  image.at(0, 0, 0) = 255;  // pure red at (0,0): catches an RGB/BGR swap
  image.at(0, 0, 1) = 0;
  image.at(0, 0, 2) = 0;
  mm::write_color_png(dir / "c.png", image);
  const mm::ColorImage back = mm::read_color_image(dir / "c.png");
  ASSERT_EQ(back.width, 4);
  ASSERT_EQ(back.height, 3);
  EXPECT_EQ(back.data, image.data);  // PNG is lossless: exact
}

TEST(ImageIo, BadImagesNameTheFile) {
  TempDir dir;
  const std::string missing =
      message_of<mm::InputError>([&] { mm::read_depth_png(dir / "nope.png", 1000.0); });
  EXPECT_HAS(missing, "nope.png");

  // An 8-bit colour PNG where a 16-bit depth PNG is expected.
  mm::write_color_png(dir / "colour.png", mm::ColorImage(2, 2));
  const std::string wrong =
      message_of<mm::InputError>([&] { mm::read_depth_png(dir / "colour.png", 1000.0); });
  EXPECT_HAS(wrong, "colour.png");
  EXPECT_HAS(wrong, "8-bit unsigned with 3 channel(s)");

  write_text(dir / "garbage.png", "not a png");
  const std::string corrupt =
      message_of<mm::InputError>([&] { mm::read_color_image(dir / "garbage.png"); });
  EXPECT_HAS(corrupt, "garbage.png");

  // 129 bytes with a broken PNG signature and "DICM" at offset 128 (found by fuzzing): OpenCV's
  // DICOM codec asserted and aborted the process on them. Only PNG and JPEG reach a decoder now.
  std::string dicom_like(128, '\0');
  dicom_like[0] = '\x89';
  dicom_like += "DICM";
  write_text(dir / "dicom.png", dicom_like);
  const std::string not_png =
      message_of<mm::InputError>([&] { mm::read_color_image(dir / "dicom.png"); });
  EXPECT_HAS(not_png, "dicom.png");
  EXPECT_HAS(not_png, "not a PNG or JPEG image");
  // A JPEG's signature where a depth PNG is expected.
  write_text(dir / "depth.jpg", std::string("\xff\xd8\xff\xe0", 4) + "JFIF");
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_depth_png(dir / "depth.jpg", 1000.0); }),
             "not a PNG image");

  // A 16-bit depth PNG where an 8-bit colour image is expected.
  mm::write_depth_png(dir / "depth.png", mm::DepthImage(2, 2, 1.0f), 1000.0);
  const std::string deep =
      message_of<mm::InputError>([&] { mm::read_color_image(dir / "depth.png"); });
  EXPECT_HAS(deep, "depth.png");
  EXPECT_HAS(deep, "16-bit");
}

// Our PNG decoder (data/src/png_decoder.cpp) against OpenCV's on real Kinect depth, whose rows use
// the Sub, Up and Paeth filters: every sample must agree exactly.
TEST(ImageIo, PngDecoderAgreesWithOpenCvOnRealDepth) {
  MM_REQUIRE_SHARED("rgbd/sevenscenes_1000");
  const fs::path dir = mm_shared_path / "robot_0" / "depth";
  for (int i = 0; i < 5; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "frame-%06d.depth.png", i * 200);
    const mm::DepthImage ours = mm::read_depth_png(dir / name, 1000.0);
    const cv::Mat theirs = cv::imread((dir / name).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(theirs.type(), CV_16UC1);
    ASSERT_EQ(ours.width, theirs.cols);
    ASSERT_EQ(ours.height, theirs.rows);
    std::size_t differing = 0, measured = 0;
    for (int v = 0; v < theirs.rows; ++v) {
      for (int u = 0; u < theirs.cols; ++u) {
        const std::uint16_t raw = theirs.at<std::uint16_t>(v, u);
        measured += raw > 0;
        differing += ours.at(u, v) != float(raw) * float(1.0 / 1000.0);
      }
    }
    EXPECT_EQ(differing, 0u) << name;
    EXPECT_GT(measured, 100000u) << name;  // a real depth image, not an empty one
  }
}

// Grey, grey + alpha, RGB and RGBA PNGs of noise (every row filter gets chosen by the encoder)
// read as OpenCV reads them, converted to RGB.
TEST(ImageIo, PngLayoutsDecodeAsOpenCv) {
  TempDir dir;
  cv::RNG rng(7);
  const std::pair<int, int> layouts[] = {
      {CV_8UC1, cv::COLOR_GRAY2RGB}, {CV_8UC3, cv::COLOR_BGR2RGB}, {CV_8UC4, cv::COLOR_BGRA2RGB}};
  for (const auto& [type, conversion] : layouts) {
    cv::Mat image(37, 53, type);
    rng.fill(image, cv::RNG::UNIFORM, 0, 256);
    image(cv::Rect(0, 0, 53, 10)) = cv::Scalar::all(90);  // flat rows: other filters win there
    const fs::path file = dir / ("layout" + std::to_string(type) + ".png");
    ASSERT_TRUE(cv::imwrite(file.string(), image));
    cv::Mat expected;
    cv::cvtColor(cv::imread(file.string(), cv::IMREAD_UNCHANGED), expected, conversion);
    const mm::ColorImage ours = mm::read_color_image(file);
    ASSERT_EQ(ours.width, 53);
    ASSERT_EQ(ours.height, 37);
    std::size_t differing = 0;
    for (int v = 0; v < 37; ++v) {
      differing += std::memcmp(ours.pixel(0, v), expected.ptr<std::uint8_t>(v), 53 * 3) != 0;
    }
    EXPECT_EQ(differing, 0u) << "type " << type;
  }
}

// Every row filter on 16-bit depth, each row filtered here as the PNG specification (section 9)
// defines it, decoded by our decoder to exactly the samples written.
TEST(ImageIo, DepthPngWithEveryFilterReadsExactly) {
  TempDir dir;
  const int width = 13, height = 10, bpp = 2;
  std::mt19937 rng(5);
  std::vector<std::uint8_t> raw(std::size_t(width) * bpp * height);
  for (std::uint8_t& b : raw) b = std::uint8_t(rng());
  const std::size_t row_bytes = std::size_t(width) * bpp;
  auto at = [&](int y, long i) -> int {  // unfiltered byte, 0 outside the image
    return y < 0 || i < 0 ? 0 : raw[std::size_t(y) * row_bytes + std::size_t(i)];
  };
  auto paeth = [](int a, int b, int c) {
    const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
    return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
  };
  std::string scanlines;
  for (int y = 0; y < height; ++y) {
    const int filter = y % 5;
    scanlines += char(filter);
    for (long i = 0; i < long(row_bytes); ++i) {
      const int x = at(y, i), a = at(y, i - bpp), b = at(y - 1, i), c = at(y - 1, i - bpp);
      const int predicted = filter == 0   ? 0
                            : filter == 1 ? a
                            : filter == 2 ? b
                            : filter == 3 ? (a + b) / 2
                                          : paeth(a, b, c);
      scanlines += char(std::uint8_t(x - predicted));
    }
  }
  write_text(dir / "f.png", hand_made_png(width, height, 16, 0, 0, scanlines));
  const mm::DepthImage depth = mm::read_depth_png(dir / "f.png", 1000.0);
  ASSERT_EQ(depth.width, width);
  ASSERT_EQ(depth.height, height);
  EXPECT_EQ(depth_samples_differing(
                depth, [&](int u, int v) { return at(v, 2 * u) << 8 | at(v, 2 * u + 1); }),
            0u);
}

// A 4-bit palette PNG (libpng's path): each pixel gets its palette entry's RGB.
TEST(ImageIo, PalettePngReadsAsItsColours) {
  TempDir dir;
  const std::string palette = {char(255), 0, 0, 0, char(255), 0, 0, 0, char(255), 10, 20, 30};
  // 3 x 2 pixels, 4 bits each: row 0 indices 0 1 2, row 1 indices 3 0 1 (low nibble padding).
  const std::string rows = {0, 0x01, 0x20, 0, 0x30, 0x10};
  write_text(dir / "p.png", hand_made_png(3, 2, 4, 3, 0, rows, png_chunk("PLTE", palette)));
  const mm::ColorImage image = mm::read_color_image(dir / "p.png");
  ASSERT_EQ(image.width, 3);
  ASSERT_EQ(image.height, 2);
  const int indices[6] = {0, 1, 2, 3, 0, 1};
  for (int p = 0; p < 6; ++p) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(int(image.data[3 * p + c]), int(std::uint8_t(palette[3 * indices[p] + c])))
          << "pixel " << p << " channel " << c;
    }
  }
}

// An Adam7-interlaced 16-bit depth PNG (libpng's path) reads exactly as the samples written.
TEST(ImageIo, InterlacedDepthPngReadsExactly) {
  TempDir dir;
  const int width = 11, height = 9;
  auto sample = [&](int u, int v) { return std::uint16_t(1000 + 97 * u + 1301 * v); };
  // Adam7's seven passes: start and step in x and y (PNG specification, section 8.2).
  const int passes[7][4] = {{0, 0, 8, 8}, {4, 0, 8, 8}, {0, 4, 4, 8}, {2, 0, 4, 4},
                            {0, 2, 2, 4}, {1, 0, 2, 2}, {0, 1, 1, 2}};
  std::string scanlines;
  for (const auto& [x0, y0, dx, dy] : passes) {
    if (x0 >= width) continue;  // a pass with no column has no rows either
    for (int v = y0; v < height; v += dy) {
      scanlines += '\0';  // filter: none
      for (int u = x0; u < width; u += dx)
        scanlines += {char(sample(u, v) >> 8), char(sample(u, v))};
    }
  }
  write_text(dir / "i.png", hand_made_png(width, height, 16, 0, 1, scanlines));
  const mm::DepthImage depth = mm::read_depth_png(dir / "i.png", 1000.0);
  ASSERT_EQ(depth.width, width);
  ASSERT_EQ(depth.height, height);
  EXPECT_EQ(depth_samples_differing(depth, sample), 0u);
}

// JPEG colour frames (libjpeg-turbo) decode to the pixels OpenCV's decoder gives, in RGB; one cut
// short is refused, not filled in with grey.
TEST(ImageIo, JpegDecodesAsOpenCvAndTruncatedIsRefused) {
  TempDir dir;
  cv::Mat image(48, 64, CV_8UC3);
  cv::RNG(3).fill(image, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(image, image, cv::Size(5, 5), 2.0);
  ASSERT_TRUE(cv::imwrite((dir / "c.jpg").string(), image));
  cv::Mat expected;
  cv::cvtColor(cv::imread((dir / "c.jpg").string(), cv::IMREAD_COLOR), expected, cv::COLOR_BGR2RGB);
  const mm::ColorImage ours = mm::read_color_image(dir / "c.jpg");
  ASSERT_EQ(ours.width, 64);
  ASSERT_EQ(ours.height, 48);
  std::size_t differing = 0;
  for (int v = 0; v < 48; ++v) {
    differing += std::memcmp(ours.pixel(0, v), expected.ptr<std::uint8_t>(v), 64 * 3) != 0;
  }
  EXPECT_EQ(differing, 0u);

  std::ifstream in(dir / "c.jpg", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  write_text(dir / "cut.jpg", bytes.substr(0, bytes.size() / 2));
  const std::string message =
      message_of<mm::InputError>([&] { mm::read_color_image(dir / "cut.jpg"); });
  EXPECT_HAS(message, "cut.jpg");
  EXPECT_HAS(message, "corrupt JPEG");
}

// A header that claims more pixels than its few bytes can hold is refused before the decoder
// allocates them, on our decoder's path (16-bit grey) and on libpng's (interlaced).
TEST(ImageIo, PngClaimingAHugeImageFromFewBytesIsRefused) {
  TempDir dir;
  for (const int interlace : {0, 1}) {
    const fs::path file = dir / ("huge" + std::to_string(interlace) + ".png");
    write_text(file, hand_made_png(60000, 60000, 16, 0, interlace, std::string(8, '\0')));
    const std::string message =
        message_of<mm::InputError>([&] { mm::read_depth_png(file, 1000.0); });
    EXPECT_HAS(message, file.filename().string());
    EXPECT_HAS(message, "cannot come from a file this small");
  }
}

// A flipped bit inside the image data is caught by the chunk's CRC, not decoded into wrong depth.
TEST(ImageIo, CorruptPngIsRefusedWithTheFileName) {
  TempDir dir;
  mm::DepthImage depth(64, 48);
  for (std::size_t i = 0; i < depth.data.size(); ++i) depth.data[i] = 0.5f + 0.001f * float(i % 97);
  mm::write_depth_png(dir / "d.png", depth, 1000.0);
  std::fstream file(dir / "d.png", std::ios::in | std::ios::out | std::ios::binary);
  file.seekg(0, std::ios::end);
  const std::streamoff middle = file.tellg() / 2;
  file.seekg(middle);
  const char byte = char(file.get() ^ 0x10);
  file.seekp(middle);
  file.put(byte);
  file.close();
  const std::string message =
      message_of<mm::InputError>([&] { mm::read_depth_png(dir / "d.png", 1000.0); });
  EXPECT_HAS(message, "d.png");
  EXPECT_HAS(message, "corrupt PNG");
}

// ---------------------------------------------------------------------------------------------
// Atomic writes

// A scratch folder goes with its owner, and one that a killed process left (its pid gone: none
// exceeds the kernel's pid_max of at most 2^22) goes when the next one is made.
TEST(ScratchFolder, IsRemovedWithItAndAGoneProcessesFolderFirst) {
  const std::filesystem::path left =
      std::filesystem::temp_directory_path() / "multimesh-test-999999999-abcdef";
  std::filesystem::create_directories(left / "stages");
  std::filesystem::path made;
  {
    const mm::ScratchFolder scratch("test");
    made = scratch.path();
    EXPECT_TRUE(std::filesystem::is_directory(made));
    EXPECT_NE(made.filename().string().find("-" + std::to_string(getpid()) + "-"),
              std::string::npos);
    EXPECT_FALSE(std::filesystem::exists(left));
  }
  EXPECT_FALSE(std::filesystem::exists(made));
}

// The shares of the ranks are contiguous, cover every item once, and differ by at most one.
TEST(RankShare, ContiguousBlocksCoverEveryItemOnce) {
  for (int ranks = 1; ranks <= 5; ++ranks) {
    for (std::size_t count = 0; count <= 11; ++count) {
      std::size_t next = 0, smallest = count, largest = 0;
      for (int r = 0; r < ranks; ++r) {
        const mm::RankShare share = mm::share_of_rank(count, r, ranks);
        EXPECT_EQ(share.begin, next);
        next = share.end;
        smallest = std::min(smallest, share.end - share.begin);
        largest = std::max(largest, share.end - share.begin);
        for (std::size_t i = share.begin; i < share.end; ++i) {
          EXPECT_EQ(mm::owner_of_item(i, count, ranks), r);
        }
      }
      EXPECT_EQ(next, count);
      EXPECT_LE(largest - smallest, 1u);
    }
  }
}

TEST(AtomicWrite, ThrowingWriterLeavesNothing) {
  TempDir dir;
  EXPECT_THROW(mm::write_file_atomically(dir / "out.txt",
                                         [](const fs::path& tmp) {
                                           std::ofstream(tmp) << "half a file";
                                           throw std::runtime_error("writer failed");
                                         }),
               std::runtime_error);
  EXPECT_FALSE(fs::exists(dir / "out.txt"));
  EXPECT_EQ(count_entries(dir.path()), 0u);  // no temporary left behind either
}

TEST(AtomicWrite, ReplacesWholeFile) {
  TempDir dir;
  mm::write_text_file_atomically(dir / "a.txt", "first version, longer");
  mm::write_text_file_atomically(dir / "a.txt", "second");
  std::ifstream in(dir / "a.txt");
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(text, "second");
  EXPECT_EQ(count_entries(dir.path()), 1u);
}

TEST(AtomicWrite, FailedRenameReportsItsOwnReason) {
  TempDir dir;
  // A non-empty folder in the way: rename(file, folder) fails with EISDIR.
  write_text(dir / "target" / "inside.txt", "x");
  const std::string message = message_of<mm::OutputError>(
      [&] { mm::write_text_file_atomically(dir / "target", "contents"); });
  EXPECT_HAS(message, "target");
  // Regression: the error code was reused by the clean-up and the message said "Success".
  EXPECT_EQ(message.find(std::error_code().message()), std::string::npos) << message;
  EXPECT_EQ(count_entries(dir.path()), 1u);  // only the folder: the temporary was removed
}

TEST(AtomicWrite, RemovesTemporariesOfKilledWritersOnly) {
  TempDir dir;
  // The id of a process that has surely ended: a child that exited and was reaped.
  const pid_t child = fork();
  if (child == 0) _exit(0);
  ASSERT_GT(child, 0);
  ASSERT_EQ(waitpid(child, nullptr, 0), child);
  const std::string dead = ".a.txt.tmp." + std::to_string(child) + ".0";
  const std::string live = ".a.txt.tmp." + std::to_string(getppid()) + ".0";  // still running
  const std::string other_file = ".b.txt.tmp." + std::to_string(child) + ".0";
  for (const std::string& name : {dead, live, other_file}) write_text(dir / name, "half");
  mm::write_text_file_atomically(dir / "a.txt", "whole");
  EXPECT_FALSE(fs::exists(dir / dead));
  EXPECT_TRUE(fs::exists(dir / live));
  EXPECT_TRUE(fs::exists(dir / other_file));  // left to the next write of b.txt
  EXPECT_EQ(count_entries(dir.path()), 3u);   // a.txt, and the two temporaries that are not stale
}

// ---------------------------------------------------------------------------------------------
// Trajectory interpolation

TEST(Trajectory, MidpointInterpolation) {
  const Eigen::Vector3d axis(0.3, -0.5, 0.8);
  const mm::Pose a = make_pose(1.0, 2.0, 3.0, axis, 0.2);
  const mm::Pose b = make_pose(2.0, 0.0, 5.0, axis, 0.6);
  const mm::Trajectory trajectory({{10.0, a}, {10.4, b}});
  const std::optional<mm::Pose> mid = trajectory.at(10.2);
  ASSERT_TRUE(mid.has_value());
  // Linear in translation: the average. Slerp about a shared axis: the angle halfway, 0.4 rad.
  // 1e-12: a handful of double operations on O(1) values.
  EXPECT_NEAR((mid->translation() - Eigen::Vector3d(1.5, 1.0, 4.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(mm::rotation_angle_between(*mid, a), 0.2, 1e-12);
  EXPECT_NEAR(mm::rotation_angle_between(*mid, b), 0.2, 1e-12);
  const Eigen::AngleAxisd aa(mid->linear());
  EXPECT_NEAR(aa.angle(), 0.4, 1e-12);
  EXPECT_NEAR((aa.axis() - axis.normalized()).norm(), 0.0, 1e-12);
  // At an entry's own stamp the pose is that entry, exactly.
  EXPECT_TRUE(trajectory.at(10.0)->isApprox(a, 0.0));
}

TEST(Trajectory, NoPoseOutsideSpanOrInGap) {
  const mm::Pose p = mm::Pose::Identity();
  const mm::Trajectory trajectory({{0.0, p}, {0.1, p}, {0.7, p}, {0.8, p}});
  EXPECT_FALSE(trajectory.at(-0.01).has_value());
  EXPECT_FALSE(trajectory.at(0.81).has_value());
  EXPECT_FALSE(trajectory.at(0.4).has_value());  // between 0.1 and 0.7: a 0.6 s gap > 0.5 s
  EXPECT_TRUE(trajectory.at(0.05).has_value());
  EXPECT_TRUE(trajectory.at(0.8).has_value());
  // Regression: a NaN time passed the span check and read before the first entry.
  EXPECT_FALSE(trajectory.at(std::nan("")).has_value());
  EXPECT_FALSE(mm::Trajectory().at(0.0).has_value());
}

// ---------------------------------------------------------------------------------------------
// TUM trajectories

TEST(TumTrajectory, RoundTripWithin1e9) {
  TempDir dir;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(-3.0, 3.0);
  std::vector<mm::StampedPose> poses;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d axis(uniform(rng), uniform(rng), uniform(rng));
    poses.push_back({1305031102.175304 + i / 30.0,
                     make_pose(uniform(rng), uniform(rng), uniform(rng), axis, uniform(rng))});
  }
  mm::write_tum_trajectory(dir / "t.txt", mm::Trajectory(poses));
  const mm::Trajectory back = mm::read_tum_trajectory(dir / "t.txt");
  ASSERT_EQ(back.size(), poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    // Stamps: %.9f keeps 1e-9 s (and a Unix stamp's double has ~2.4e-7 s steps anyway, so it is
    // exact). Poses: %.17g is exact for each value; re-normalising the quaternion costs ~1e-16.
    EXPECT_NEAR(back.poses()[i].timestamp, poses[i].timestamp, 1e-9);
    EXPECT_NEAR((back.poses()[i].pose.matrix() - poses[i].pose.matrix()).norm(), 0.0, 1e-9);
  }
}

TEST(TumTrajectory, CommentsAndBlankLines) {
  TempDir dir;
  write_text(dir / "t.txt",
             "# header\n\n  \n0.5 1 2 3 0 0 0 2  # unnormalised quaternion is normalised\n"
             "\t0.6 1 2 3 0 0 1 0\r\n");
  const mm::Trajectory t = mm::read_tum_trajectory(dir / "t.txt");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t.poses()[0].timestamp, 0.5);
  EXPECT_TRUE(t.poses()[0].pose.linear().isIdentity(1e-15));
  EXPECT_NEAR(t.poses()[1].pose.linear()(0, 0), -1.0, 1e-15);  // 180 degrees about z
}

TEST(TumTrajectory, BadLinesNameFileAndLine) {
  TempDir dir;
  const std::string good = "# comment\n0.0 0 0 0 0 0 0 1\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"0.1 0 0 0 0 0 1\n", "expected 8 fields"},
      {"0.1 0 0 zero 0 0 0 1\n", "'zero'"},
      {"0.1 0 0 nan 0 0 0 1\n", "not finite"},
      {"0.1 0 0 0 0 0 0 0\n", "zero quaternion"},
      {"0.0 0 0 0 0 0 0 1\n", "duplicate timestamp"},
      {"-0.1 0 0 0 0 0 0 1\n", "unsorted timestamp"},
  };
  for (const auto& [line, expected] : cases) {
    write_text(dir / "bad.txt", good + line);
    const std::string message =
        message_of<mm::InputError>([&] { mm::read_tum_trajectory(dir / "bad.txt"); });
    EXPECT_HAS(message, "bad.txt:3:");
    EXPECT_HAS(message, expected);
  }
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_tum_trajectory(dir / "none.txt"); }),
             "none.txt");
}

// ---------------------------------------------------------------------------------------------
// Dataset manifests

namespace {

const char* const kCamera =
    "camera:\n  width: 64\n  height: 48\n  fx: 50.0\n  fy: 51.0\n  cx: 31.5\n  cy: 23.5\n"
    "  depth_scale: 5000.0\n";

/// A dataset folder with the named robot folders (empty) and `manifest` as dataset.yaml.
void make_dataset(const TempDir& dir, const std::string& manifest,
                  const std::vector<std::string>& folders = {"ra", "rb"}) {
  for (const std::string& f : folders) fs::create_directories(dir / f);
  write_text(dir / "dataset.yaml", manifest);
}

std::string load_error(const TempDir& dir) {
  return message_of<mm::InputError>([&] { mm::load_dataset(dir.path()); });
}

}  // namespace

TEST(Dataset, LoadsRobotsCamerasAndPaths) {
  TempDir dir;
  write_text(dir / "ra" / "odometry.txt", "");
  write_text(dir / "lc.txt", "");
  make_dataset(dir, std::string("name: demo\n") + kCamera +
                        "robots:\n"
                        "  - id: 0\n    sequence: ra\n    odometry: ra/odometry.txt\n"
                        "  - id: \"b\"\n    sequence: ./rb\n"
                        "    camera:\n      fx: 60.0\n"  // a partial override
                        "loop_closures: lc.txt\nfuture_key: 3\n");
  // spdlog's default logger writes to stdout: the unknown key is named there.
  testing::internal::CaptureStdout();
  const mm::DatasetManifest d = mm::load_dataset(dir.path());
  EXPECT_HAS(testing::internal::GetCapturedStdout(), "unknown key 'future_key'");
  EXPECT_EQ(d.name, "demo");
  ASSERT_EQ(d.robots.size(), 2u);
  EXPECT_EQ(d.robots[0].id, "0");  // a YAML number reads as the string it is written as
  EXPECT_EQ(d.robots[1].id, "b");
  EXPECT_EQ(d.robots[0].camera.width, 64);
  EXPECT_EQ(d.robots[0].camera.fx, 50.0);
  EXPECT_EQ(d.robots[0].camera.depth_scale, 5000.0);
  EXPECT_EQ(d.robots[1].camera.fx, 60.0);  // overridden
  EXPECT_EQ(d.robots[1].camera.fy, 51.0);  // inherited from the shared block
  EXPECT_TRUE(d.robots[0].sequence_dir.is_absolute());
  EXPECT_TRUE(fs::equivalent(d.robots[1].sequence_dir, dir / "rb"));
  ASSERT_TRUE(d.robots[0].odometry.has_value());
  EXPECT_TRUE(fs::equivalent(*d.robots[0].odometry, dir / "ra" / "odometry.txt"));
  EXPECT_FALSE(d.robots[1].odometry.has_value());
  ASSERT_TRUE(d.loop_closures.has_value());
  EXPECT_TRUE(d.loop_closures->is_absolute());
  EXPECT_FALSE(d.ground_truth_mesh.has_value());
  EXPECT_EQ(&d.robot("b"), &d.robots[1]);
  EXPECT_HAS(message_of<mm::InputError>([&] { d.robot("zz"); }), "'zz'");
  // The manifest file itself may be given instead of its folder.
  EXPECT_EQ(mm::load_dataset(dir / "dataset.yaml").robots.size(), 2u);
}

TEST(Dataset, LensDistortionIsReadPerCameraAndCheckedForFiveNumbers) {
  {
    TempDir dir;  // TUM's published fr1 coefficients for the shared camera; robot b has none
    make_dataset(dir, std::string(kCamera) +
                          "  distortion: [0.2624, -0.9531, -0.0054, 0.0026, 1.1633]\n"
                          "robots:\n  - id: a\n    sequence: ra\n"
                          "  - id: b\n    sequence: rb\n"
                          "    camera:\n      distortion: [0, 0, 0, 0, 0]\n");
    const mm::DatasetManifest d = mm::load_dataset(dir.path());
    EXPECT_TRUE(d.robots[0].camera.distorted());
    EXPECT_EQ(d.robots[0].camera.distortion[1], -0.9531);
    EXPECT_EQ(d.robots[0].camera.distortion[4], 1.1633);
    EXPECT_FALSE(d.robots[1].camera.distorted());
  }
  for (const char* bad : {"[0.1, 0.2]", "[0.1, 0.2, 0.0, 0.0, nope]", "0.1"}) {
    TempDir dir;  // line 9: after the seven camera keys
    make_dataset(dir, std::string(kCamera) + "  distortion: " + bad +
                          "\nrobots:\n  - id: a\n    sequence: ra\n");
    const std::string e = load_error(dir);
    EXPECT_HAS(e, "dataset.yaml:9:");
    EXPECT_HAS(e, "distortion");
  }
}

TEST(Undistortion, RecordedPixelsReturnToWhereAPinholeCameraSeesThem) {
  // A smooth depth field over the pinhole image, z(x, y) = 2 + 0.5 x + 0.25 y in normalised
  // coordinates, recorded through TUM's fr1 lens: each recorded pixel holds the depth of the
  // pinhole point the lens bent onto it (cv::undistortPoints, an independent inverse). After
  // undistortion each pixel holds its own point's depth again, to the nearest pixel's step.
  mm::PinholeCamera camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = 517.3;
  camera.fy = 516.5;
  camera.cx = 318.6;
  camera.cy = 255.3;
  camera.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
  const auto z_at = [](double x, double y) { return 2.0 + 0.5 * x + 0.25 * y; };
  std::vector<cv::Point2d> recorded_pixels;
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) recorded_pixels.emplace_back(u, v);
  std::vector<cv::Point2d> normalised;
  const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::undistortPoints(recorded_pixels, normalised, K,
                      std::vector<double>(camera.distortion.begin(), camera.distortion.end()));
  mm::DepthImage recorded(camera.width, camera.height, 0.0f);
  for (std::size_t i = 0; i < normalised.size(); ++i) {
    recorded.data[i] = float(z_at(normalised[i].x, normalised[i].y));
  }
  const mm::Undistortion* undistortion = mm::undistortion_of(camera);
  ASSERT_NE(undistortion, nullptr);
  const mm::DepthImage out = undistortion->depth(recorded);
  // One pixel of the field is 0.5 / 517 + 0.25 / 516 = 0.0015 m: nearest-pixel resampling is
  // within a pixel's step (x 1.5 for the lens' stretch), and without undistortion the recorded
  // image is centimetres off away from the centre.
  double worst = 0, worst_recorded = 0;
  for (int v = 40; v < camera.height - 40; ++v) {
    for (int u = 40; u < camera.width - 40; ++u) {
      const double z = z_at((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy);
      ASSERT_GT(out.at(u, v), 0.0f) << u << " " << v;
      worst = std::max(worst, std::abs(out.at(u, v) - z));
      worst_recorded = std::max(worst_recorded, std::abs(recorded.at(u, v) - z));
    }
  }
  EXPECT_LT(worst, 0.0025);
  EXPECT_GT(worst_recorded, 0.01);
  // The same tables for the same camera; none for a camera without distortion.
  EXPECT_EQ(mm::undistortion_of(camera), undistortion);
  camera.distortion = {};
  EXPECT_EQ(mm::undistortion_of(camera), nullptr);
}

TEST(Dataset, BadManifestsNameTheProblem) {
  {
    TempDir dir;
    EXPECT_HAS(load_error(dir), "dataset.yaml");  // no manifest in the folder
  }
  {
    TempDir dir;
    make_dataset(dir, std::string(kCamera) + "robots:\n  - id: a\n    sequence: [ra\n");
    const std::string e = load_error(dir);
    EXPECT_HAS(e, "dataset.yaml:");
    EXPECT_HAS(e, "YAML syntax error");
  }
  {
    TempDir dir;  // line 1 "camera:", fx is missing; the message names the key
    make_dataset(dir,
                 "camera:\n  width: 64\n  height: 48\n  fy: 1\n  cx: 1\n  cy: 1\n"
                 "  depth_scale: 1000\nrobots:\n  - id: a\n    sequence: ra\n");
    const std::string e = load_error(dir);
    EXPECT_HAS(e, "dataset.yaml:2:");
    EXPECT_HAS(e, "missing key 'fx'");
  }
  {
    TempDir dir;
    make_dataset(dir, std::string(kCamera) +
                          "robots:\n  - id: a\n    sequence: ra\n    camera:\n"
                          "      fx: fast\n");
    const std::string e = load_error(dir);
    EXPECT_HAS(e, "dataset.yaml:13:");
    EXPECT_HAS(e, "'fx' is not a number: 'fast'");
  }
  {
    TempDir dir;
    make_dataset(dir, std::string(kCamera) +
                          "robots:\n  - id: a\n    sequence: ra\n"
                          "  - id: a\n    sequence: rb\n");
    const std::string e = load_error(dir);
    EXPECT_HAS(e, "dataset.yaml:12:");  // the second entry's line
    EXPECT_HAS(e, "robot id 'a' is given twice");
  }
  {
    TempDir dir;
    make_dataset(dir, std::string(kCamera) + "robots:\n  - id: a\n    sequence: nowhere\n");
    const std::string e = load_error(dir);
    EXPECT_HAS(e, "dataset.yaml:11:");
    EXPECT_HAS(e, "nowhere");
  }
  {
    TempDir dir;
    make_dataset(dir, std::string(kCamera) + "robots:\n  - id: a b\n    sequence: ra\n");
    const std::string e = load_error(dir);
    EXPECT_HAS(e, "dataset.yaml:10:");
    EXPECT_HAS(e, "must not contain blanks");
  }
  {
    TempDir dir;
    make_dataset(dir, std::string(kCamera) + "robots: []\n");
    EXPECT_HAS(load_error(dir), "no robots");
  }
  {
    TempDir dir;
    make_dataset(dir, "robots:\n  - id: a\n    sequence: ra\n");
    EXPECT_HAS(load_error(dir), "no 'camera'");
  }
  {
    TempDir dir;
    make_dataset(dir, std::string(kCamera) +
                          "robots:\n  - id: a\n    sequence: ra\n    groundtruth: gt.txt\n");
    EXPECT_HAS(load_error(dir), "gt.txt");  // a named optional file must exist
  }
}

// ---------------------------------------------------------------------------------------------
// Loop closures

TEST(LoopClosures, RoundTripAndBadLines) {
  TempDir dir;
  std::vector<mm::LoopClosure> closures(2);
  closures[0] = {"a", 1000.366667, "b", 1004.1,
                 make_pose(0.412, -0.031, 0.118, Eigen::Vector3d(1, 2, 3), 0.05)};
  closures[1] = {"0", 0.5, "0", 12.25, make_pose(-1, 0, 2, Eigen::Vector3d(0, 0, 1), -2.5)};
  mm::write_loop_closures(dir / "lc.txt", closures);
  const std::vector<mm::LoopClosure> back = mm::read_loop_closures(dir / "lc.txt");
  ASSERT_EQ(back.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back[i].robot_i, closures[i].robot_i);
    EXPECT_EQ(back[i].robot_j, closures[i].robot_j);
    // Stamps of up to 9 decimals are written exactly; %.17g keeps the pose to the last bit
    // (up to the quaternion's re-normalisation, ~1e-16).
    EXPECT_EQ(back[i].stamp_i, closures[i].stamp_i);
    EXPECT_EQ(back[i].stamp_j, closures[i].stamp_j);
    EXPECT_NEAR((back[i].T_ci_cj.matrix() - closures[i].T_ci_cj.matrix()).norm(), 0.0, 1e-12);
    EXPECT_EQ(back[i].line, i + 2);  // after the header comment
  }
  write_text(dir / "bad.txt",
             "# robot_i ...\na 1.0 b 2.0 0 0 0 0 0 0 1\na 1.0 b 2.0 0 0 0 0 0 0\n");
  std::string e = message_of<mm::InputError>([&] { mm::read_loop_closures(dir / "bad.txt"); });
  EXPECT_HAS(e, "bad.txt:3:");
  EXPECT_HAS(e, "expected 11 fields");
  write_text(dir / "bad.txt", "a 1.0 b x 0 0 0 0 0 0 1\n");
  e = message_of<mm::InputError>([&] { mm::read_loop_closures(dir / "bad.txt"); });
  EXPECT_HAS(e, "bad.txt:1:");
  EXPECT_HAS(e, "stamp_j");
  write_text(dir / "bad.txt", "a 1.0 b 2 0 0 0 0 0 0 0\n");
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_loop_closures(dir / "bad.txt"); }),
             "zero quaternion");
  closures[0].robot_i = "has space";
  EXPECT_THROW(mm::write_loop_closures(dir / "out.txt", closures), mm::OutputError);
  EXPECT_FALSE(fs::exists(dir / "out.txt"));
}

TEST(LoopClosures, LineNumbersCountCommentsAndBlankLines) {
  TempDir dir;
  write_text(dir / "lc.txt",
             "# header\n\na 1 b 2 0 0 0 0 0 0 1\n   # indented comment\n\t\n"
             "a 3 b 4 0 0 0 0 0 0 1  # trailing comment\n");
  const std::vector<mm::LoopClosure> back = mm::read_loop_closures(dir / "lc.txt");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].line, 3u);
  EXPECT_EQ(back[1].line, 6u);
  EXPECT_EQ(back[1].stamp_j, 4.0);
}

TEST(ClosureTruth, RoundTripFlagsAndBadLines) {
  TempDir dir;
  std::vector<mm::ClosureTruth> truth(3);
  truth[0].truth = {"a", 1.5, "b", 2.25, make_pose(0.1, 0.2, 0.3, Eigen::Vector3d(1, 0, 0), 0.4)};
  truth[1].truth = {"b", 3.0, "b", 9.0, make_pose(-1, 0, 0, Eigen::Vector3d(0, 1, 0), -0.7)};
  truth[1].inlier = false;
  truth[2].truth = {"a", 4.0, "a", 5.0, mm::Pose::Identity()};
  mm::write_closure_truth(dir / "t.txt", truth);
  const std::vector<mm::ClosureTruth> back = mm::read_closure_truth_records(dir / "t.txt");
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(back[i].truth.robot_j, truth[i].truth.robot_j);
    EXPECT_EQ(back[i].truth.stamp_i, truth[i].truth.stamp_i);
    EXPECT_EQ(back[i].inlier, truth[i].inlier);
    EXPECT_NEAR((back[i].truth.T_ci_cj.matrix() - truth[i].truth.T_ci_cj.matrix()).norm(), 0.0,
                1e-12);
  }
  EXPECT_EQ(mm::read_closure_truth(dir / "t.txt"), (std::vector<bool>{true, false, true}));
  // The dataset's comment rules: blank lines, whole-line and trailing '#' comments are skipped.
  write_text(dir / "c.txt", "\n  # note\na 1 b 2 0 0 0 0 0 0 1 0 # outlier\n\n");
  EXPECT_EQ(mm::read_closure_truth(dir / "c.txt"), std::vector<bool>{false});
  write_text(dir / "bad.txt", "# h\na 1 b 2 0 0 0 0 0 0 1 1\na 1 b 2 0 0 0 0 0 0 1 2\n");
  std::string e = message_of<mm::InputError>([&] { mm::read_closure_truth(dir / "bad.txt"); });
  EXPECT_HAS(e, "bad.txt:3:");
  EXPECT_HAS(e, "inlier must be 1 or 0");
  write_text(dir / "bad.txt", "a 1 b 2 0 0 0 0 0 0 1\n");
  e = message_of<mm::InputError>([&] { mm::read_closure_truth(dir / "bad.txt"); });
  EXPECT_HAS(e, "bad.txt:1:");
  EXPECT_HAS(e, "expected 12 fields");
  EXPECT_THROW(mm::read_closure_truth(dir / "missing.txt"), mm::InputError);
}

TEST(ClosureEvidence, RoundTripAndBadLines) {
  TempDir dir;
  mm::ClosureEvidence e;
  e.closure = {"a", 1000.366667, "b", 1004.1, mm::Pose::Identity()};
  // A symmetric positive definite information with cross terms, of a closure's magnitudes.
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Identity();
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) A(r, c) += 0.1 * (r + 1) * (c % 3) - 0.05 * c;
  const Eigen::Matrix<double, 6, 6> M = 1e5 * A.transpose() * A;
  e.information = M + M.transpose();  // symmetric to the last bit, as the file stores it
  e.inliers = 57;
  e.score = 0.213;
  e.overlap = 0.83;
  e.rms = 0.0041;
  mm::write_closure_evidence(dir / "info.txt", {e, e});
  const std::vector<mm::ClosureEvidence> back = mm::read_closure_evidence(dir / "info.txt");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].closure.robot_i, "a");
  EXPECT_EQ(back[1].closure.stamp_j, 1004.1);
  EXPECT_EQ(back[1].inliers, 57u);
  EXPECT_DOUBLE_EQ(back[1].score, 0.213);
  EXPECT_DOUBLE_EQ(back[1].rms, 0.0041);
  // %.17g: every entry read back to the last bit, the lower triangle mirrored from the upper.
  EXPECT_EQ(back[1].information, e.information);
  write_text(dir / "bad.txt", "a 1.0 b 2.0 5 0.1 0.5 0.01 1 2 3\n");
  std::string m = message_of<mm::InputError>([&] { mm::read_closure_evidence(dir / "bad.txt"); });
  EXPECT_HAS(m, "bad.txt:1:");
  EXPECT_HAS(m, "expected 29 fields");
  std::string line = "a 1.0 b 2.0 -5 0.1 0.5 0.01";
  for (int k = 0; k < 21; ++k) line += " 1";
  write_text(dir / "bad.txt", line + "\n");
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_closure_evidence(dir / "bad.txt"); }),
             "inliers");
}

// ---------------------------------------------------------------------------------------------
// Image lists, association, sequences

TEST(ImageList, BadLinesNameFileAndLine) {
  TempDir dir;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"0.2 depth/b.png extra\n", "expected 2 fields"},
      {"0.2\n", "expected 2 fields"},
      {"later depth/b.png\n", "'later'"},
      {"0.1 depth/b.png\n", "duplicate timestamp"},
      {"0.05 depth/b.png\n", "unsorted timestamp"},
  };
  for (const auto& [line, expected] : cases) {
    write_text(dir / "depth.txt", "# header\n0.1 depth/a.png\n" + line);
    const std::string e =
        message_of<mm::InputError>([&] { mm::read_image_list(dir / "depth.txt"); });
    EXPECT_HAS(e, "depth.txt:3:");
    EXPECT_HAS(e, expected);
  }
}

TEST(Associate, NearestWithinMaxDt) {
  auto list = [](std::vector<double> stamps) {
    std::vector<mm::ImageEntry> entries;
    for (double t : stamps) entries.push_back({t, "x.png"});
    return entries;
  };
  // 0.5 +- 2^-7 are exact binary fractions: a true tie.
  const auto result = mm::associate(list({0.0, 0.1, 0.2, 0.3, 0.5}),
                                    list({0.005, 0.095, 0.13, 0.31, 0.4921875, 0.5078125}), 0.02);
  ASSERT_EQ(result.size(), 5u);
  EXPECT_EQ(result[0], std::optional<std::size_t>(0));
  EXPECT_EQ(result[1], std::optional<std::size_t>(1));
  EXPECT_FALSE(result[2].has_value());  // nearest is 70 ms away
  EXPECT_EQ(result[3], std::optional<std::size_t>(3));
  EXPECT_EQ(result[4], std::optional<std::size_t>(4));  // a 7.8 ms tie: the earlier one

  // Against brute force on random stamps: the chosen colour is the nearest one (ties aside).
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  std::vector<double> ds(300), cs(280);
  for (double& t : ds) t = u(rng);
  for (double& t : cs) t = u(rng);
  std::sort(ds.begin(), ds.end());
  std::sort(cs.begin(), cs.end());
  const auto fast = mm::associate(list(ds), list(cs), 0.02);
  for (std::size_t i = 0; i < ds.size(); ++i) {
    double best = 1e9;
    for (double c : cs) best = std::min(best, std::abs(c - ds[i]));
    ASSERT_EQ(fast[i].has_value(), best <= 0.02) << i;
    if (fast[i]) {
      EXPECT_EQ(std::abs(cs[*fast[i]] - ds[i]), best) << i;
    }
  }
}

namespace {

/// A 5-frame sequence at 10 Hz (stamps 1.0 .. 1.4) with an 8x6 camera; colour for frames 0-3.
mm::RobotRecording make_sequence(const TempDir& dir) {
  mm::RobotRecording robot;
  robot.id = "a";
  robot.sequence_dir = dir / "seq";
  robot.camera.width = 8;
  robot.camera.height = 6;
  robot.camera.fx = robot.camera.fy = 10;
  robot.camera.depth_scale = 1000;
  std::string depth_list = "# stamp path\n";
  std::string rgb_list;
  for (int i = 0; i < 5; ++i) {
    const std::string name = std::to_string(i) + ".png";
    mm::write_depth_png(robot.sequence_dir / "depth" / name, mm::DepthImage(8, 6, 1.0f + i), 1000);
    depth_list += std::to_string(1.0 + 0.1 * i) + " depth/" + name + "\n";
    if (i < 4) {
      mm::write_color_png(robot.sequence_dir / "rgb" / name,
                          mm::ColorImage(8, 6, static_cast<std::uint8_t>(10 * i)));
      rgb_list += std::to_string(1.005 + 0.1 * i) + " rgb/" + name + "\n";
    }
  }
  write_text(robot.sequence_dir / "depth.txt", depth_list);
  write_text(robot.sequence_dir / "rgb.txt", rgb_list);
  return robot;
}

/// Poses from 1.05 s to 1.5 s: frame 0 (1.0 s) has none.
mm::Trajectory make_poses() {
  std::vector<mm::StampedPose> poses;
  for (int i = 0; i < 10; ++i) {
    poses.push_back({1.05 + 0.05 * i, make_pose(i, 0, 0, Eigen::Vector3d::UnitZ(), 0.0)});
  }
  return mm::Trajectory(poses);
}

}  // namespace

TEST(SequenceReader, StreamsFramesWithPosesAndColour) {
  TempDir dir;
  const mm::RobotRecording robot = make_sequence(dir);
  mm::SequenceReader reader(robot, make_poses(), {});
  EXPECT_EQ(reader.total_frames(), 5u);
  EXPECT_EQ(reader.frames_to_visit(), 5u);
  std::vector<mm::Frame> frames;
  mm::Frame frame;
  while (reader.next(frame)) frames.push_back(frame);
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(reader.frames_skipped(), 1u);
  ASSERT_EQ(reader.skip_reasons().size(), 1u);
  EXPECT_HAS(reader.skip_reasons()[0], "frame 0 (1.000000000, depth/0.png): no pose");
  EXPECT_EQ(frames[0].index, 1u);
  EXPECT_EQ(frames[0].depth_path, "depth/1.png");
  EXPECT_NEAR(frames[0].depth.at(3, 2), 2.0f, 1e-6);  // written as 2 m at 1 mm steps: exact
  // Trajectory entries every 50 ms from 1.05 s with x = their index, so x = (t - 1.05) / 0.05:
  // frame 1 (1.1 s) has x = 1, frame 3 (1.3 s) x = 5. The stamps differ from the entries' by
  // ~1e-15 s (decimal vs binary), so 1e-9 is ample.
  EXPECT_NEAR(frames[0].T_world_camera.translation().x(), 1.0, 1e-9);
  EXPECT_NEAR(frames[2].T_world_camera.translation().x(), 5.0, 1e-9);
  ASSERT_TRUE(frames[0].color.has_value());
  EXPECT_EQ(frames[0].color->at(0, 0, 0), 10);
  EXPECT_FALSE(frames[3].color.has_value());  // frame 4 has no colour entry
  EXPECT_EQ(reader.color_size_mismatches(), 0u);

  mm::SequenceReader strided(robot, make_poses(), {true, 2, 0});
  EXPECT_EQ(strided.frames_to_visit(), 3u);  // frames 0, 2, 4
  std::vector<std::size_t> indices;
  while (strided.next(frame)) indices.push_back(frame.index);
  EXPECT_EQ(indices, (std::vector<std::size_t>{2, 4}));  // 0 has no pose
  mm::SequenceReader capped(robot, make_poses(), {false, 1, 3});
  EXPECT_EQ(capped.frames_to_visit(), 3u);
  indices.clear();
  while (capped.next(frame)) {
    indices.push_back(frame.index);
    EXPECT_FALSE(frame.color.has_value());  // load_color = false
  }
  EXPECT_EQ(indices, (std::vector<std::size_t>{1, 2}));
}

TEST(SequenceReader, BrokenRecordingsNameFrameAndFile) {
  {
    TempDir dir;
    mm::RobotRecording robot = make_sequence(dir);
    robot.camera.width = 9;  // every depth image is 8 wide
    mm::SequenceReader reader(robot, make_poses(), {});
    mm::Frame frame;
    const std::string e = message_of<mm::InputError>([&] { reader.next(frame); });
    EXPECT_HAS(e, "frame 1 ");
    EXPECT_HAS(e, "1.png");
    EXPECT_HAS(e, "8x6");
    EXPECT_HAS(e, "9x6");
  }
  {
    TempDir dir;
    const mm::RobotRecording robot = make_sequence(dir);
    fs::remove(robot.sequence_dir / "depth" / "2.png");
    mm::SequenceReader reader(robot, make_poses(), {});
    mm::Frame frame;
    EXPECT_TRUE(reader.next(frame));
    const std::string e = message_of<mm::InputError>([&] { reader.next(frame); });
    EXPECT_HAS(e, "frame 2 ");
    EXPECT_HAS(e, "2.png");
    EXPECT_HAS(e, "not found");
  }
  {
    TempDir dir;
    const mm::RobotRecording robot = make_sequence(dir);
    fs::remove(robot.sequence_dir / "rgb" / "1.png");
    mm::SequenceReader reader(robot, make_poses(), {});
    mm::Frame frame;
    const std::string e = message_of<mm::InputError>([&] { reader.next(frame); });
    EXPECT_HAS(e, "rgb.txt");
    EXPECT_HAS(e, "rgb/1.png");
  }
  {
    TempDir dir;  // a colour image of another size is kept, and counted
    const mm::RobotRecording robot = make_sequence(dir);
    mm::write_color_png(robot.sequence_dir / "rgb" / "1.png", mm::ColorImage(16, 12));
    mm::SequenceReader reader(robot, make_poses(), {});
    mm::Frame frame;
    ASSERT_TRUE(reader.next(frame));
    ASSERT_TRUE(frame.color.has_value());
    EXPECT_EQ(frame.color->width, 16);
    EXPECT_EQ(reader.color_size_mismatches(), 1u);
  }
  {
    TempDir dir;  // no rgb.txt: frames come without colour
    const mm::RobotRecording robot = make_sequence(dir);
    fs::remove(robot.sequence_dir / "rgb.txt");
    mm::SequenceReader reader(robot, make_poses(), {});
    mm::Frame frame;
    ASSERT_TRUE(reader.next(frame));
    EXPECT_FALSE(frame.color.has_value());
  }
}

namespace {

/// What one item of a sequence read tells its consumer, in a comparable form.
struct ReadOutcome {
  bool have = false;
  std::string error;
  std::size_t newly_skipped = 0;
  std::size_t index = 0;
  float depth = 0;
  int color_width = -1;
  bool operator==(const ReadOutcome& o) const {
    return have == o.have && error == o.error && newly_skipped == o.newly_skipped &&
           index == o.index && depth == o.depth && color_width == o.color_width;
  }
};

ReadOutcome outcome_of(const mm::FramePrefetcher::Item& item) {
  ReadOutcome o;
  o.have = item.have;
  o.newly_skipped = item.newly_skipped;
  if (item.error) {
    try {
      std::rethrow_exception(item.error);
    } catch (const std::exception& e) {
      o.error = e.what();
    }
  }
  if (item.have) {
    o.index = item.frame.index;
    o.depth = item.frame.depth.at(0, 0);
    o.color_width = item.frame.color ? item.frame.color->width : -1;
  }
  return o;
}

}  // namespace

TEST(FramePrefetcher, GivesWhatReadingInLineGivesWithAnyNumberOfWorkers) {
  TempDir dir;
  const mm::RobotRecording robot = make_sequence(dir);
  fs::remove(robot.sequence_dir / "depth" / "2.png");  // frame 2: an error, then reading goes on
  mm::write_color_png(robot.sequence_dir / "rgb" / "3.png", mm::ColorImage(16, 12));
  // In line: frame 0 has no pose (skipped), 1 is read, 2 throws, 3 (odd colour) and 4 are read.
  std::vector<ReadOutcome> expected;
  {
    mm::SequenceReader reader(robot, make_poses(), {});
    for (;;) {
      mm::FramePrefetcher::Item item;
      const std::size_t skipped_before = reader.frames_skipped();
      try {
        item.have = reader.next(item.frame);
      } catch (...) {
        item.error = std::current_exception();
      }
      item.newly_skipped = reader.frames_skipped() - skipped_before;
      expected.push_back(outcome_of(item));
      if (!item.have && !item.error) break;
    }
    EXPECT_EQ(reader.color_size_mismatches(), 1u);
  }
  ASSERT_EQ(expected.size(), 5u);  // 1, 2 (error), 3, 4, the end
  EXPECT_EQ(expected[0].newly_skipped, 1u);
  EXPECT_HAS(expected[1].error, "2.png");
  for (std::size_t workers : {1, 2, 4}) {
    for (int repeat = 0; repeat < 20; ++repeat) {  // thread timings differ from run to run
      mm::SequenceReader reader(robot, make_poses(), {});
      std::vector<ReadOutcome> got;
      {
        mm::FramePrefetcher prefetcher(reader, 3, workers);
        for (;;) {
          got.push_back(outcome_of(prefetcher.next()));
          if (!got.back().have && got.back().error.empty()) break;
        }
      }
      ASSERT_TRUE(got == expected) << workers << " workers, repeat " << repeat;
      EXPECT_EQ(reader.color_size_mismatches(), 1u);
      EXPECT_EQ(reader.frames_skipped(), 1u);
    }
  }
  // A consumer that stops early (its destructor joins workers still decoding) is fine too.
  mm::SequenceReader reader(robot, make_poses(), {});
  mm::FramePrefetcher prefetcher(reader, 4, 2);
  EXPECT_TRUE(prefetcher.next().have);
}

TEST(SharedData, SevenScenes1000) {
  MM_REQUIRE_SHARED("rgbd/sevenscenes_1000");
  const mm::DatasetManifest dataset = mm::load_dataset(mm_shared_path);
  ASSERT_EQ(dataset.robots.size(), 1u);
  const mm::RobotRecording& robot = dataset.robot("0");
  ASSERT_TRUE(robot.groundtruth.has_value());
  const mm::Trajectory groundtruth = mm::read_tum_trajectory(*robot.groundtruth);
  // Every depth stamp has a pose: checked on the lists, without decoding 1000 images (~30 s here).
  const auto depth_entries = mm::read_image_list(robot.sequence_dir / "depth.txt");
  ASSERT_EQ(depth_entries.size(), 1000u);
  for (const mm::ImageEntry& e : depth_entries)
    EXPECT_TRUE(groundtruth.at(e.timestamp)) << e.timestamp;

  // Frames 0, 250, 500, 750 through the reader.
  mm::SequenceReader reader(robot, groundtruth, {true, 250, 0});
  EXPECT_EQ(reader.total_frames(), 1000u);
  EXPECT_EQ(reader.frames_to_visit(), 4u);
  mm::Frame frame;
  ASSERT_TRUE(reader.next(frame));
  EXPECT_EQ(frame.index, 0u);
  EXPECT_EQ(frame.depth.width, 640);
  EXPECT_EQ(frame.depth.height, 480);
  // Frame 0 sits at groundtruth line 1's stamp: its pose is that line, not an interpolation.
  // Line 1: 0.000000 -0.340456340 0.016469818 0.296569170 -0.000212229 -0.160835970 ...
  EXPECT_EQ(frame.timestamp, groundtruth.poses()[0].timestamp);
  EXPECT_TRUE(frame.T_world_camera.isApprox(groundtruth.poses()[0].pose, 1e-15));
  EXPECT_NEAR(frame.T_world_camera.translation().x(), -0.340456340, 1e-12);
  ASSERT_TRUE(frame.color.has_value());
  EXPECT_EQ(frame.color->width, 640);
  std::size_t yielded = 0;
  do {
    ++yielded;
    std::vector<float> valid;
    for (float d : frame.depth.data) {
      if (d > 0) valid.push_back(d);
    }
    ASSERT_GT(valid.size(), frame.depth.data.size() / 2);  // Kinect v1 sees most pixels indoors
    std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
    const float median = valid[valid.size() / 2];
    // An indoor 7-Scenes view: metres, not millimetres (a depth_scale mistake gives 1000x).
    EXPECT_GT(median, 0.5f) << frame.index;
    EXPECT_LT(median, 4.0f) << frame.index;
  } while (reader.next(frame));
  EXPECT_EQ(yielded, 4u);
  EXPECT_EQ(reader.frames_skipped(), 0u);
}

// ---------------------------------------------------------------------------------------------
// Meshes

namespace {

/// A small bumpy grid (distinct positions, so vertices can be matched by position) with every
/// attribute.
mm::TriangleMesh make_grid_mesh(int n) {
  mm::TriangleMesh m;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      m.vertices.emplace_back(0.1f * i, -0.37f * j, std::sin(0.7f * i + 0.3f * j) / 3.0f);
      m.colors.emplace_back(std::uint8_t(i * 37), std::uint8_t(j * 59), std::uint8_t(i * j));
      m.robot_ids.push_back(std::uint16_t(i < n / 2 ? 0 : 65535));
    }
  }
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i;
      m.triangles.emplace_back(a, a + 1, a + n);
      m.triangles.emplace_back(a + 1, a + n + 1, a + n);
    }
  }
  mm::compute_vertex_normals(m);
  return m;
}

}  // namespace

TEST(MeshIo, PlyRoundTripIsExact) {
  TempDir dir;
  const mm::TriangleMesh full = make_grid_mesh(9);
  mm::TriangleMesh bare = full;  // and the same without any optional attribute
  bare.normals.clear();
  bare.colors.clear();
  bare.robot_ids.clear();
  for (const mm::TriangleMesh* m : {&full, static_cast<const mm::TriangleMesh*>(&bare)}) {
    mm::write_mesh(dir / "m.PLY", *m);  // the extension is case-insensitive
    const mm::TriangleMesh back = mm::read_mesh(dir / "m.PLY");
    // Binary float32 / uint8 / uint16 in, the same out: bit-exact, same order.
    EXPECT_EQ(back.vertices, m->vertices);
    EXPECT_EQ(back.normals, m->normals);
    EXPECT_EQ(back.colors, m->colors);
    EXPECT_EQ(back.robot_ids, m->robot_ids);
    EXPECT_EQ(back.triangles, m->triangles);
  }
}

TEST(MeshIo, ObjRoundTripKeepsGeometryAndColour) {
  TempDir dir;
  mm::TriangleMesh mesh = make_grid_mesh(7);
  mesh.robot_ids.clear();  // OBJ has no robot ids
  mm::write_mesh(dir / "m.obj", mesh);
  const mm::TriangleMesh back = mm::read_mesh(dir / "m.obj");
  ASSERT_EQ(back.num_vertices(), mesh.num_vertices());
  ASSERT_EQ(back.num_triangles(), mesh.num_triangles());
  ASSERT_TRUE(back.has_colors());
  ASSERT_TRUE(back.has_normals());
  // assimp re-orders vertices by first use: match them by position (distinct in this grid).
  std::map<std::tuple<float, float, float>, int> original;
  for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
    const Eigen::Vector3f& v = mesh.vertices[i];
    original[{v.x(), v.y(), v.z()}] = int(i);
  }
  std::vector<int> to_original(back.num_vertices(), -1);
  for (std::size_t i = 0; i < back.num_vertices(); ++i) {
    const Eigen::Vector3f& v = back.vertices[i];
    const auto it = original.find({v.x(), v.y(), v.z()});
    ASSERT_NE(it, original.end()) << "vertex " << i
                                  << " is not bit-exact (%.9g is exact for float)";
    to_original[i] = it->second;
    EXPECT_EQ(back.colors[i], mesh.colors[it->second]);  // 6 digits of c/255 recover c exactly
    // Normals in %.9g are exact too; assimp re-normalises them (float rounding, ~1e-7).
    EXPECT_NEAR((back.normals[i] - mesh.normals[it->second]).norm(), 0.0f, 1e-6f);
  }
  for (std::size_t f = 0; f < back.num_triangles(); ++f) {
    const Eigen::Vector3i t = back.triangles[f];
    EXPECT_EQ(Eigen::Vector3i(to_original[t[0]], to_original[t[1]], to_original[t[2]]),
              mesh.triangles[f]);  // same faces, same winding, same order
  }
}

TEST(MeshIo, AsciiPlyWithPolygonsAndFloatColours) {
  TempDir dir;
  write_text(dir / "quad.ply",
             "ply\r\nformat ascii 1.0\ncomment from another tool\nelement vertex 4\n"
             "property double x\nproperty double y\nproperty double z\n"
             "property float red\nproperty float green\nproperty float blue\n"
             "property float confidence\n"
             "element face 1\nproperty list uchar uint vertex_index\nproperty uchar flags\n"
             "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
             "0 0 0 1 0 0 0.5\n1 0 0 0 1 0 0.5\n1 1 0 0 0 1 0.5\n0 1 0 1 1 1 0.5\n"
             "4 0 1 2 3 7\n0 1\n");
  const mm::TriangleMesh m = mm::read_mesh(dir / "quad.ply");
  ASSERT_EQ(m.num_vertices(), 4u);
  EXPECT_EQ(m.vertices[2], Eigen::Vector3f(1, 1, 0));
  ASSERT_TRUE(m.has_colors());
  EXPECT_EQ(m.colors[1], mm::Rgb8(0, 255, 0));
  EXPECT_FALSE(m.has_normals());
  ASSERT_EQ(m.num_triangles(), 2u);  // the quad as a fan
  EXPECT_EQ(m.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.triangles[1], Eigen::Vector3i(0, 2, 3));
}

TEST(MeshIo, BadMeshesNameTheFile) {
  TempDir dir;
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_mesh(dir / "none.ply"); }), "none.ply");
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_mesh(dir / "none.obj"); }), "none.obj");
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::mesh_format_of("x.stl"); }), "x.stl");
  EXPECT_EQ(mm::mesh_format_of("a/b.Obj"), mm::MeshFormat::kObj);

  mm::write_mesh(dir / "m.ply", make_grid_mesh(4));
  {  // truncated: the file ends inside the faces
    std::ifstream in(dir / "m.ply", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    write_text(dir / "cut.ply", bytes.substr(0, bytes.size() - 5));
  }
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_mesh(dir / "cut.ply"); }), "cut.ply");
  write_text(dir / "badface.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
             "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  const std::string e = message_of<mm::InputError>([&] { mm::read_mesh(dir / "badface.ply"); });
  EXPECT_HAS(e, "badface.ply:13:");
  EXPECT_HAS(e, "names vertex 3");
  // A double position beyond a float's range (found by fuzzing) would become an infinite vertex.
  write_text(dir / "huge.ply",
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\nproperty double y\n"
             "property double z\nend_header\n0 1e300 0\n");
  const std::string huge = message_of<mm::InputError>([&] { mm::read_mesh(dir / "huge.ply"); });
  EXPECT_HAS(huge, "huge.ply:8:");
  EXPECT_HAS(huge, "vertex 0 is beyond the range of a float");
  // Two vertex elements (found by fuzzing): the second replaced the first's positions only.
  write_text(dir / "twice.ply",
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
             "property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
             "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
             "end_header\n0 0 0 0 0 1\n1 0 0\n0 1 0\n");
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_mesh(dir / "twice.ply"); }),
             "more than one vertex element");
  write_text(dir / "header.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float8 x\n");
  EXPECT_HAS(message_of<mm::InputError>([&] { mm::read_mesh(dir / "header.ply"); }),
             "header.ply:4:");

  mm::TriangleMesh inconsistent = make_grid_mesh(3);
  inconsistent.colors.pop_back();
  EXPECT_THROW(mm::write_mesh(dir / "bad.ply", inconsistent), mm::OutputError);
  inconsistent = make_grid_mesh(3);
  inconsistent.triangles[0][1] = 9;
  EXPECT_THROW(mm::write_mesh(dir / "bad.obj", inconsistent), mm::OutputError);
  EXPECT_THROW(mm::write_mesh(dir / "bad.stl", make_grid_mesh(3)), mm::OutputError);
  EXPECT_FALSE(fs::exists(dir / "bad.ply"));
  EXPECT_FALSE(fs::exists(dir / "bad.obj"));
}

// ---------------------------------------------------------------------------------------------
// g2o pose graphs

namespace {

const std::string kInfo21 =
    " 1 0 0 0 0 0  1 0 0 0 0  1 0 0 0  1 0 0  1 0  1";  // identity, upper triangle

std::string g2o_vertex(mm::Key id, double x) {
  return "VERTEX_SE3:QUAT " + std::to_string(id) + " " + std::to_string(x) + " 0 0 0 0 0 1\n";
}
std::string g2o_edge(mm::Key from, mm::Key to, const std::string& info = kInfo21) {
  return "EDGE_SE3:QUAT " + std::to_string(from) + " " + std::to_string(to) + " 1 0 0 0 0 0 1" +
         info + "\n";
}

}  // namespace

TEST(G2o, RoundTripIsExact) {
  TempDir dir;
  mm::PoseGraph graph;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (char robot : {'a', 'b'}) {
    for (std::uint64_t i = 0; i < 5; ++i) {
      graph.vertices[mm::make_key(robot, i)] =
          make_pose(u(rng), u(rng), u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)), u(rng));
    }
  }
  mm::PoseGraphEdge edge;
  edge.from = mm::make_key('a', 3);
  edge.to = mm::make_key('b', 1);
  edge.measurement = make_pose(0.1, 0.2, 0.3, Eigen::Vector3d(1, 0, 0), 0.3);
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Random();
  edge.information = a * a.transpose() + Eigen::Matrix<double, 6, 6>::Identity();  // SPD
  graph.edges.push_back(edge);
  edge.from = mm::make_key('a', 0);
  edge.to = mm::make_key('a', 1);
  graph.edges.push_back(edge);
  mm::write_g2o(dir / "g.g2o", graph);
  const mm::PoseGraph back = mm::read_g2o({dir / "g.g2o"});
  ASSERT_EQ(back.vertices.size(), 10u);
  ASSERT_EQ(back.edges.size(), 2u);
  for (const auto& [key, pose] : graph.vertices) {
    ASSERT_EQ(back.vertices.count(key), 1u);
    // %.17g is exact; the quaternion <-> matrix conversions cost a few 1e-16.
    EXPECT_NEAR((back.vertices.at(key).matrix() - pose.matrix()).norm(), 0.0, 1e-12);
  }
  EXPECT_EQ(back.edges[0].from, graph.edges[0].from);
  EXPECT_EQ(back.edges[0].to, graph.edges[0].to);
  EXPECT_EQ(back.edges[0].information, graph.edges[0].information);  // symmetric, exact
  EXPECT_NEAR((back.edges[0].measurement.matrix() - edge.measurement.matrix()).norm(), 0.0, 1e-12);
  EXPECT_EQ(back.edges[0].kind, mm::EdgeKind::kLoopClosure);  // inter-robot
  EXPECT_EQ(back.edges[1].kind, mm::EdgeKind::kOdometry);     // a0 -> a1
  // Vertices come first in the file, so that any g2o tool can read it.
  std::ifstream in(dir / "g.g2o");
  std::string first;
  in >> first;
  EXPECT_EQ(first, "VERTEX_SE3:QUAT");
}

TEST(G2o, MultiRobotFilesMergeAndDropRepeatedInterRobotEdges) {
  TempDir dir;
  const mm::Key a0 = mm::make_key('a', 0), a1 = mm::make_key('a', 1);
  const mm::Key b0 = mm::make_key('b', 0), b1 = mm::make_key('b', 1);
  // Each robot's file holds its vertices, its odometry and the shared inter-robot edge a1-b0,
  // and robot b's file repeats vertex a1 (the same value).
  write_text(dir / "0.g2o", g2o_vertex(a0, 0) + g2o_vertex(a1, 1) + g2o_edge(a0, a1) +
                                g2o_edge(a1, b0) + "FIX " + std::to_string(a0) + "\n");
  write_text(dir / "1.g2o", g2o_vertex(b0, 5) + g2o_vertex(b1, 6) + g2o_vertex(a1, 1) +
                                g2o_edge(b0, b1) + g2o_edge(a1, b0) + g2o_edge(a1, b0));
  const mm::PoseGraph graph = mm::read_g2o({dir / "0.g2o", dir / "1.g2o"});
  EXPECT_EQ(graph.vertices.size(), 4u);
  // 2 odometry + a1-b0 once from file 0 + twice from file 1, of which one is the copy of
  // file 0's and the other a second measurement within file 1.
  EXPECT_EQ(graph.edges.size(), 4u);
  EXPECT_EQ(mm::key_robot(graph.vertices.begin()->first), 'a');
}

TEST(G2o, SharesMergedAreTheGraphReadWhole) {
  // Three files, each robot's in one, shared out as a distributed run would: file 0 alone, files
  // 1-2 together. Every edge of the shares, put together and merged, is read_g2o's list: the same
  // edges in the same order, a copy in another file dropped, a repeat within one file kept.
  TempDir dir;
  const mm::Key a0 = mm::make_key('a', 0), a1 = mm::make_key('a', 1);
  const mm::Key b0 = mm::make_key('b', 0), c0 = mm::make_key('c', 0);
  write_text(dir / "a.g2o", g2o_vertex(a0, 0) + g2o_vertex(a1, 1) + g2o_edge(a0, a1) +
                                g2o_edge(a1, b0) + g2o_edge(a1, c0));
  write_text(dir / "b.g2o", g2o_vertex(b0, 5) + g2o_edge(a1, b0) + g2o_edge(a1, b0));
  write_text(dir / "c.g2o", g2o_vertex(c0, 7) + g2o_edge(a1, c0) + g2o_edge(b0, c0));
  const std::vector<std::filesystem::path> files = {dir / "a.g2o", dir / "b.g2o", dir / "c.g2o"};
  const mm::PoseGraph whole = mm::read_g2o(files);
  ASSERT_EQ(whole.edges.size(), 5u);  // a0-a1, a1-b0, a1-c0, a1-b0 (b's second), b0-c0

  const mm::PoseGraphShare first = mm::read_g2o_share(files, {0});
  const mm::PoseGraphShare rest = mm::read_g2o_share(files, {1, 2});
  EXPECT_EQ(first.vertices.size(), 2u);
  EXPECT_EQ(rest.vertices.size(), 2u);
  EXPECT_EQ(first.edges.size(), 3u);  // edges to b and c kept though their vertices are elsewhere
  EXPECT_EQ(rest.edges.size(), 4u);   // b's a1-b0 twice, c's a1-c0, b0-c0
  EXPECT_EQ(rest.origins[0].file, 1u);
  EXPECT_EQ(rest.origins[0].line, 2u);
  mm::PoseGraphShare both = rest;  // in the wrong order on purpose: merging sorts by origin
  both.edges.insert(both.edges.end(), first.edges.begin(), first.edges.end());
  both.origins.insert(both.origins.end(), first.origins.begin(), first.origins.end());
  const mm::PoseGraphShare merged = mm::merge_edge_copies(both);
  ASSERT_EQ(merged.edges.size(), whole.edges.size());
  for (std::size_t e = 0; e < whole.edges.size(); ++e) {
    EXPECT_EQ(merged.edges[e].from, whole.edges[e].from) << e;
    EXPECT_EQ(merged.edges[e].to, whole.edges[e].to) << e;
  }
  EXPECT_EQ(merged.origins[3].file, 1u);  // the kept repeat is b's second a1-b0
  EXPECT_EQ(merged.origins[3].line, 3u);
}

TEST(G2o, PerRobotFilesReadBackAsTheGraph) {
  TempDir dir;
  const mm::Key a0 = mm::make_key('a', 0), a1 = mm::make_key('a', 1);
  const mm::Key b0 = mm::make_key('b', 0);
  write_text(dir / "g.g2o", g2o_vertex(a0, 0) + g2o_vertex(a1, 1) + g2o_vertex(b0, 2) +
                                g2o_edge(a0, a1) + g2o_edge(b0, a1) + g2o_edge(a1, b0));
  const mm::PoseGraph graph = mm::read_g2o({dir / "g.g2o"});
  const std::vector<std::filesystem::path> files = mm::write_g2o_per_robot(dir.path(), graph);
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0].filename(), "a.g2o");
  EXPECT_EQ(files[1].filename(), "b.g2o");
  const mm::PoseGraph back = mm::read_g2o(files);
  EXPECT_EQ(back.vertices.size(), 3u);
  EXPECT_EQ(back.edges.size(), 3u);  // each edge once, in the file of its first vertex
  EXPECT_EQ(mm::read_g2o_share(files, {1}).edges.size(), 1u);  // b0-a1
}

TEST(G2o, BadGraphsNameFileAndLine) {
  TempDir dir;
  const std::string head = g2o_vertex(0, 0) + g2o_vertex(1, 1);  // lines 1-2
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"VERTEX_SE3:QUAT 2 0 0 0 0 0 1\n", "must have 9 fields"},
      {"EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0\n", "must have 31 fields"},
      {"VERTEX_SE3:QUAT -2 0 0 0 0 0 0 1\n", "vertex id"},
      {"VERTEX_SE3:QUAT 2 nan 0 0 0 0 0 1\n", "not finite"},
      {"VERTEX_SE3:QUAT 2 0 0 0 0 0 0 0\n", "zero quaternion"},
      {g2o_edge(0, 1, " 1 0 0 0 0 0  1 0 0 0 0  1 0 0 0  1 0 0  1 0  -1"), "positive definite"},
      {g2o_edge(0, 1, " 1 0 0 0 0 0  1 0 0 0 0  1 0 0 0  1 0 0  1 0  0"), "positive definite"},
      {g2o_edge(0, 7), "vertex 7, which no file defines"},
      {g2o_vertex(1, 1.5), "vertex 1 was defined differently at"},
  };
  for (const auto& [line, expected] : cases) {
    write_text(dir / "bad.g2o", head + line);
    const std::string e = message_of<mm::InputError>([&] { mm::read_g2o({dir / "bad.g2o"}); });
    EXPECT_HAS(e, "bad.g2o:3:");
    EXPECT_HAS(e, expected);
  }
  // Indefinite only through the translation-rotation cross block (as 5021 edges of SE-Sync's
  // cubicle.g2o): read as SE-Sync does, with the cross block dropped.
  write_text(dir / "cross.g2o",
             head + g2o_edge(0, 1, " 1 0 0 5 0 0  1 0 0 0 0  1 0 0 0  1 0 0  1 0  1"));
  const mm::PoseGraph cross = mm::read_g2o({dir / "cross.g2o"});
  ASSERT_EQ(cross.edges.size(), 1u);
  EXPECT_EQ(cross.edges[0].information, (Eigen::Matrix<double, 6, 6>::Identity()));
  // An edge to a vertex that only a later file defines is fine; one that no file defines names
  // the edge's own file and line.
  write_text(dir / "a.g2o", g2o_vertex(0, 0) + g2o_edge(0, 1) + g2o_edge(0, 2));
  write_text(dir / "b.g2o", g2o_vertex(1, 1));
  const std::string e = message_of<mm::InputError>([&] {
    mm::read_g2o({dir / "a.g2o", dir / "b.g2o"});
  });
  EXPECT_HAS(e, "a.g2o:3:");
  EXPECT_HAS(e, "vertex 2");
  // The same vertex in two files with different values names both places.
  write_text(dir / "c.g2o", g2o_vertex(1, 1.001));
  const std::string conflict = message_of<mm::InputError>([&] {
    mm::read_g2o({dir / "b.g2o", dir / "c.g2o"});
  });
  EXPECT_HAS(conflict, "c.g2o:1:");
  EXPECT_HAS(conflict, "b.g2o:1");
}

TEST(SharedData, EveryPoseGraphReads) {
  MM_REQUIRE_SHARED("pose_graphs");
  // A folder of per-robot files (0.g2o, 1.g2o, ...) is one graph; any other file stands alone.
  std::map<fs::path, std::vector<fs::path>> robot_sets;
  std::vector<fs::path> single;
  for (const auto& entry : fs::recursive_directory_iterator(mm_shared_path)) {
    if (entry.path().extension() != ".g2o") continue;
    const std::string stem = entry.path().stem().string();
    const bool per_robot = std::all_of(stem.begin(), stem.end(), ::isdigit);
    if (per_robot) {
      robot_sets[entry.path().parent_path()].push_back(entry.path());
    } else {
      single.push_back(entry.path());
    }
  }
  std::map<std::string, std::pair<std::size_t, std::size_t>> counts;
  for (const fs::path& file : single) {
    const mm::PoseGraph g = mm::read_g2o({file});
    EXPECT_FALSE(g.edges.empty()) << file;
    counts[file.stem().string()] = {g.vertices.size(), g.edges.size()};
  }
  for (auto& [folder, files] : robot_sets) {
    std::sort(files.begin(), files.end());
    const mm::PoseGraph g = mm::read_g2o(files);
    // Each robot's file adds one robot character to the keys.
    std::set<char> robots;
    for (const auto& [key, pose] : g.vertices) robots.insert(mm::key_robot(key));
    EXPECT_EQ(robots.size(), files.size()) << folder;
    const fs::path full = folder / "fullGraph.g2o";
    if (fs::exists(full)) {
      // The per-robot files, with repeated inter-robot edges dropped, are the full graph.
      const mm::PoseGraph whole = mm::read_g2o({full});
      EXPECT_EQ(g.vertices.size(), whole.vertices.size()) << folder;
      EXPECT_EQ(g.edges.size(), whole.edges.size()) << folder;
    }
  }
  EXPECT_GE(robot_sets.size(), 13u);
  // SE-Sync's tables (reference-notes.md): poses / edges.
  EXPECT_EQ(counts["sphere2500"], std::make_pair(std::size_t(2500), std::size_t(4949)));
  EXPECT_EQ(counts["torus3D"], std::make_pair(std::size_t(5000), std::size_t(9048)));
  EXPECT_EQ(counts["cubicle"], std::make_pair(std::size_t(5750), std::size_t(16869)));
}

// ---------------------------------------------------------------------------------------------
// odometry_stats.json

TEST(OdometryStats, RoundTripKeepsEveryField) {
  TempDir dir;
  mm::OdometryStats stats;
  stats.dataset = "room";
  mm::RobotOdometryStats robot;
  robot.robot = "a";
  robot.frames = 3;
  robot.failures = 1;
  robot.seconds = 0.25;
  robot.colour_use = "degenerate_directions";
  robot.colour_pull_median = 3134.25;
  robot.repeated_frames = 1;
  robot.segments = {{0, 1, 10.0, 10.033333, 2}, {2, 2, 10.066667, 10.066667, 1}};
  mm::FrameTrackingQuality q;
  q.frame_index = 2;
  q.timestamp = 10.066667;
  q.segment = 1;
  q.keyframe = true;
  q.repeated = true;
  q.failure = mm::TrackingFailure::kJump;
  q.samples = 70000;
  q.inliers = 1234;
  q.inlier_fraction = 1234.0 / 70000.0;
  q.geometric_rms_m = 0.0123;
  q.photometric_rms = 0.045;
  q.conditioning = 3.5e-3;
  q.geometric_conditioning = 1e-9;
  q.iterations = 17;
  robot.frame_quality = {q};
  stats.robots = {robot};
  mm::write_odometry_stats(dir / "odometry_stats.json", stats);
  const mm::OdometryStats back = mm::read_odometry_stats(dir / "odometry_stats.json");
  ASSERT_EQ(back.robots.size(), 1u);
  const mm::RobotOdometryStats& r = back.robots[0];
  EXPECT_EQ(back.dataset, "room");
  EXPECT_EQ(r.robot, "a");
  EXPECT_EQ(r.failures, 1u);
  EXPECT_EQ(r.colour_use, "degenerate_directions");
  EXPECT_EQ(r.colour_pull_median, 3134.25);
  EXPECT_EQ(r.repeated_frames, 1u);
  ASSERT_EQ(r.segments.size(), 2u);
  EXPECT_EQ(r.segments[1].first_frame, 2u);
  EXPECT_NEAR(r.segments[0].last_stamp, 10.033333, 1e-9);
  ASSERT_EQ(r.frame_quality.size(), 1u);
  const mm::FrameTrackingQuality& b = r.frame_quality[0];
  EXPECT_EQ(b.failure, mm::TrackingFailure::kJump);
  EXPECT_TRUE(b.keyframe);
  EXPECT_TRUE(b.repeated);
  EXPECT_EQ(b.inliers, 1234u);
  EXPECT_NEAR(b.geometric_rms_m, 0.0123, 1e-15);  // JSON keeps doubles exactly
  EXPECT_NEAR(b.geometric_conditioning, 1e-9, 1e-24);
  EXPECT_EQ(b.iterations, 17);
}

TEST(OdometryStats, BadFilesNameTheFileAndTheField) {
  TempDir dir;
  std::ofstream(dir / "broken.json") << "{\"version\": 1, \"dataset\": \"x\", \"robots\": "
                                        "[{\"robot\": \"a\", \"frames\": 1}]}";
  try {
    mm::read_odometry_stats(dir / "broken.json");
    FAIL() << "no error for a robot without its fields";
  } catch (const mm::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("failures"), std::string::npos);
  }
  std::ofstream(dir / "text.json") << "not json";
  EXPECT_THROW(mm::read_odometry_stats(dir / "text.json"), mm::InputError);
  EXPECT_THROW(mm::tracking_failure_from_name("lost", "frame 3"), mm::InputError);
}

// TUM's published calibration (vision.in.tum.de, file formats): fr1's colour camera and its
// distortion, fr3's without; a camera given by its numbers; anything else named in the error.
TEST(TumFolders, CamerasArePublishedOnesOrGivenNumbers) {
  const mm::PinholeCamera fr1 = mm::tum_camera("fr1");
  EXPECT_EQ(fr1.width, 640);
  EXPECT_DOUBLE_EQ(fr1.fx, 517.3);
  EXPECT_DOUBLE_EQ(fr1.cy, 255.3);
  EXPECT_DOUBLE_EQ(fr1.depth_scale, 5000.0);
  EXPECT_DOUBLE_EQ(fr1.distortion[0], 0.2624);
  EXPECT_DOUBLE_EQ(fr1.distortion[4], 1.1633);
  EXPECT_FALSE(mm::tum_camera("fr3").distorted());
  const mm::PinholeCamera given = mm::tum_camera("320,240,262.5,262.5,159.5,119.5,1000");
  EXPECT_EQ(given.height, 240);
  EXPECT_DOUBLE_EQ(given.cx, 159.5);
  EXPECT_DOUBLE_EQ(given.depth_scale, 1000.0);
  EXPECT_DOUBLE_EQ(mm::tum_camera("64,48,50,50,31.5,23.5").depth_scale, 5000.0);
  for (const char* bad : {"fr4", "640,480,525", "640.5,480,525,525,319.5,239.5", "a,b,c,d,e,f"}) {
    try {
      mm::tum_camera(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const mm::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}
