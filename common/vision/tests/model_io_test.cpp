// Model files: what is saved is loaded bit for bit in every format, and a file that is not a
// model of this version, or is damaged, is refused with its name and the problem.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <opencv2/core/persistence.hpp>
#include <sstream>
#include <string>

#include "binpick/testing/temp_dir.hpp"
#include "binpick/vision/shape_model.hpp"
#include "drawing.hpp"

namespace binpick::vision {
namespace {

// A model made by hand, so these tests do not depend on training.
ShapeModel hand_made() {
  ShapeModel m;
  m.name = "hand made: with spaces";
  m.template_size = {64, 48};
  m.origin = {31.5f, 23.25f};
  m.contrast = 42.125f;
  m.min_contrast = 14.0f;
  m.angle_step_deg = 1.2345678901234567;
  for (int l = 0; l < 3; ++l) {
    ModelLevel level;
    const int n = 40 >> l;
    for (int i = 0; i < n; ++i) {
      const double t = 2 * CV_PI * i / n + 0.1 * l;
      const float r = 20.f / static_cast<float>(1 << l) + 0.123f * static_cast<float>(i % 3);
      level.points.emplace_back(r * static_cast<float>(std::cos(t)),
                                r * static_cast<float>(std::sin(t)));
      const cv::Point2f d(static_cast<float>(std::cos(t + 0.3)),
                          static_cast<float>(std::sin(t + 0.3)));
      level.directions.push_back(d);
      level.radius_px =
          std::max(level.radius_px, static_cast<float>(cv::norm(level.points.back())));
    }
    m.levels.push_back(level);
  }
  return m;
}

void expect_same(const ShapeModel& a, const ShapeModel& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.template_size, b.template_size);
  EXPECT_EQ(a.origin, b.origin);
  EXPECT_EQ(a.contrast, b.contrast);
  EXPECT_EQ(a.min_contrast, b.min_contrast);
  EXPECT_EQ(a.angle_step_deg, b.angle_step_deg);
  ASSERT_EQ(a.levels.size(), b.levels.size());
  for (std::size_t l = 0; l < a.levels.size(); ++l) {
    EXPECT_EQ(a.levels[l].radius_px, b.levels[l].radius_px) << "level " << l;
    EXPECT_EQ(a.levels[l].points, b.levels[l].points) << "level " << l;
    EXPECT_EQ(a.levels[l].directions, b.levels[l].directions) << "level " << l;
  }
}

TEST(ModelFile, HandMadeModelRoundTripsExactlyInYamlGzipAndJson) {
  const testkit::TempDir dir;
  const auto model = hand_made();
  for (const char* name : {"m.yml", "m.yaml", "m.yml.gz", "m.json"}) {
    SCOPED_TRACE(name);
    const auto path = dir.path() + "/" + name;
    save_shape_model(model, path);
    expect_same(load_shape_model(path), model);
  }
  // The gzipped file really is compressed.
  EXPECT_LT(std::filesystem::file_size(dir.path() + "/m.yml.gz"),
            std::filesystem::file_size(dir.path() + "/m.yml") / 2);
}

TEST(ModelFile, TrainedModelRoundTripsAndMatchesTheSame) {
  using testing::disc_part;
  using testing::Pose;
  const cv::Mat train = testing::draw({161, 161}, {{disc_part(), Pose{80, 80}}});
  const auto model = create_shape_model(train, cv::Rect(30, 30, 101, 101), {}, {.name = "disc"});
  const testkit::TempDir dir;
  const auto path = dir.path() + "/disc.yml.gz";
  save_shape_model(model, path);
  const auto loaded = load_shape_model(path);
  expect_same(loaded, model);
  const cv::Mat scene = testing::draw({161, 161}, {{disc_part(), Pose{81.3, 79.6, 47}}});
  const auto a = find_shape_models(scene, {model});
  const auto b = find_shape_models(scene, {loaded});
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(a[0].x_px, b[0].x_px);
  EXPECT_EQ(a[0].y_px, b[0].y_px);
  EXPECT_EQ(a[0].angle_deg, b[0].angle_deg);
  EXPECT_EQ(a[0].score, b[0].score);
}

// The file format written by hand, so that tests can break one thing at a time.
struct RawLevel {
  double radius = 20;
  std::vector<float> points{20, 0, 0, 20, -20, 0, 0, -20};
  std::vector<float> directions{1, 0, 0, 1, -1, 0, 0, -1};
};

struct RawModel {
  std::string format = "binpick-shape-model";
  int version = shape_model_file_version;
  std::vector<int> template_size{50, 50};
  double contrast = 30;
  std::vector<RawLevel> levels{RawLevel{}};
  std::string skip;  // a key left out
};

void write_raw(const RawModel& m, const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  auto key = [&](const char* k) {
    if (m.skip != k) fs << k;
    return m.skip != k;
  };
  if (key("format")) fs << m.format;
  if (key("version")) fs << m.version;
  if (key("name")) fs << "raw";
  if (key("template_size")) fs << m.template_size;
  if (key("origin")) fs << std::vector<float>{24.5f, 24.5f};
  if (key("contrast")) fs << m.contrast;
  if (key("min_contrast")) fs << 10.0;
  if (key("angle_step_deg")) fs << 2.8;
  if (key("levels")) {
    fs << "[";
    for (const auto& l : m.levels) {
      fs << "{"
         << "radius_px" << l.radius << "points" << l.points << "directions" << l.directions << "}";
    }
    fs << "]";
  }
}

// The message load_shape_model gives for `path`; a failure when it loads.
std::string load_error(const std::string& path) {
  try {
    load_shape_model(path);
  } catch (const VisionError& e) {
    return e.what();
  }
  ADD_FAILURE() << path << " loaded";
  return "";
}

// Writes `m` to a fresh file and expects loading it to fail with "<file>: ...<problem>...".
void expect_refused(const RawModel& m, const std::string& problem, const char* name = "m.yml") {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/" + name;
  write_raw(m, path);
  const auto message = load_error(path);
  EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
  EXPECT_NE(message.find(problem), std::string::npos) << message;
}

TEST(ModelFile, TheRawWriterWritesALoadableFile) {
  const testkit::TempDir dir;
  write_raw({}, dir.path() + "/m.json");
  const auto m = load_shape_model(dir.path() + "/m.json");
  ASSERT_EQ(m.levels.size(), 1u);
  EXPECT_EQ(m.levels[0].points.size(), 4u);
  EXPECT_EQ(m.levels[0].points[1], cv::Point2f(0, 20));
  EXPECT_EQ(m.name, "raw");
}

TEST(ModelFile, AnotherVersionIsRefusedNamingFoundAndExpected) {
  RawModel m;
  m.version = shape_model_file_version + 1;
  expect_refused(m, "version " + std::to_string(shape_model_file_version + 1) +
                        ", expected version " + std::to_string(shape_model_file_version));
  expect_refused(m, "version " + std::to_string(shape_model_file_version + 1), "m.json");
}

TEST(ModelFile, AFileOfAnotherKindIsNotAModel) {
  RawModel m;
  m.format = "something-else";
  expect_refused(m, "not a shape model file");
  m = {};
  m.skip = "format";
  expect_refused(m, "not a shape model file");
  const testkit::TempDir dir;
  const auto path = dir.write("params.yml", "%YAML:1.0\n---\nthreshold: 3\n");
  EXPECT_NE(load_error(path).find(path + ": not a shape model file"), std::string::npos);
}

TEST(ModelFile, MissingKeysAreNamed) {
  for (const char* key : {"version", "name", "template_size", "origin", "contrast", "min_contrast",
                          "angle_step_deg", "levels"}) {
    RawModel m;
    m.skip = key;
    expect_refused(m, std::string("'") + key + "' is missing");
  }
}

TEST(ModelFile, InconsistentOrInvalidDataIsRefused) {
  {
    RawModel m;
    m.levels[0].directions.resize(6);
    expect_refused(m, "levels[0]: 4 points but 3 directions");
  }
  {
    RawModel m;
    m.levels.push_back(RawLevel{});
    m.levels[1].points.pop_back();
    expect_refused(m, "expected x,y pairs");
  }
  {
    RawModel m;
    m.levels[0].directions[2] = -2;
    expect_refused(m, "levels[0]: direction 1 is not a unit vector");
  }
  {
    RawModel m;
    m.levels[0].points[3] = std::numeric_limits<float>::quiet_NaN();
    expect_refused(m, "'points'[3] is not finite");
  }
  {
    RawModel m;
    m.levels[0].points[0] = std::numeric_limits<float>::infinity();
    expect_refused(m, "'points'[0] is not finite", "m.json");
  }
  {
    RawModel m;
    m.contrast = std::numeric_limits<double>::quiet_NaN();
    expect_refused(m, "'contrast' is not finite");
  }
  {
    RawModel m;
    m.levels[0].radius = 5;
    expect_refused(m, "levels[0]: radius_px 5.000000 is smaller than its farthest point");
  }
  {
    RawModel m;
    m.levels.clear();
    expect_refused(m, "no levels");
  }
  {
    RawModel m;
    m.levels[0].points.clear();
    m.levels[0].directions.clear();
    expect_refused(m, "levels[0]: no points");
  }
  {
    RawModel m;
    m.template_size = {50, 0};
    expect_refused(m, "template_size must be positive");
  }
  {
    RawModel m;
    m.template_size = {50};
    expect_refused(m, "'template_size' has 1 numbers, expected 2");
  }
}

TEST(ModelFile, MissingDamagedAndUnreadableFilesAreNamed) {
  const testkit::TempDir dir;
  const auto missing = dir.path() + "/none.yml";
  EXPECT_EQ(load_error(missing), missing + ": no such file");
  EXPECT_EQ(load_error(dir.path()), dir.path() + ": not a regular file");

  // Cut in the middle of the points of a saved model.
  const auto whole = dir.path() + "/whole.yml";
  save_shape_model(hand_made(), whole);
  std::stringstream text;
  text << std::ifstream(whole).rdbuf();
  const auto cut = text.str().substr(0, text.str().size() / 2);
  const auto truncated = dir.write("truncated.yml", cut);
  auto message = load_error(truncated);
  EXPECT_EQ(message.rfind(truncated + ": ", 0), 0u) << message;

  const auto garbage = dir.write("garbage.yml", std::string("\x01\x02{{[[: \xff\xfe", 10));
  message = load_error(garbage);
  EXPECT_EQ(message.rfind(garbage + ": ", 0), 0u) << message;

  const auto gz = dir.path() + "/whole.yml.gz";
  save_shape_model(hand_made(), gz);
  std::stringstream bytes;
  bytes << std::ifstream(gz, std::ios::binary).rdbuf();
  const auto half_gz = dir.write("half.yml.gz", bytes.str().substr(0, bytes.str().size() / 2));
  message = load_error(half_gz);
  EXPECT_EQ(message.rfind(half_gz + ": ", 0), 0u) << message;

  const auto json =
      dir.write("broken.json", "{ \"format\": \"binpick-shape-model\", \"version\": ");
  message = load_error(json);
  EXPECT_EQ(message.rfind(json + ": not a valid model file: line 1: ", 0), 0u) << message;
  // A parse error says where.
  const auto yaml = dir.write(
      "broken.yml", "%YAML:1.0\n---\nformat: binpick-shape-model\nlevels: [ 1, 2\n  3 ]\n");
  EXPECT_EQ(load_error(yaml),
            yaml + ": not a valid model file: line 5: Missing , between the elements");
}

TEST(ModelFile, SaveRefusesAnInvalidModelAndAnUnwritablePath) {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/m.yml";
  try {
    save_shape_model(ShapeModel{}, path);
    ADD_FAILURE() << "saved an empty model";
  } catch (const VisionError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ": ", 0), 0u) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(path)) << "nothing is written for a refused model";
  auto bad = hand_made();
  bad.levels[1].directions.pop_back();
  try {
    save_shape_model(bad, path);
    ADD_FAILURE() << "saved an inconsistent model";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("levels[1]: 20 points but 19 directions"),
              std::string::npos)
        << e.what();
  }
  const auto unwritable = dir.path() + "/no/such/dir/m.yml";
  try {
    save_shape_model(hand_made(), unwritable);
    ADD_FAILURE() << "wrote into a missing directory";
  } catch (const VisionError& e) {
    EXPECT_EQ(std::string(e.what()),
              unwritable + ": cannot be written: no directory " + dir.path() + "/no/such/dir");
  }
}

}  // namespace
}  // namespace binpick::vision
