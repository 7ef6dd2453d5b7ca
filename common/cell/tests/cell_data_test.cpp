#include "binpick/cell/cell_data.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "binpick/testing/temp_dir.hpp"

using namespace binpick;

namespace {

cell::PartRegistration sample_registration(const cell::CellData& data) {
  cell::PartRegistration r;
  r.part = "wheel_hub";
  std::filesystem::create_directories(data.part_folder(r.part));
  for (const char* file : {"overview_0.yml", "overview_1.yml", "fine_0.yml"}) {
    std::ofstream(data.part_folder(r.part) / file) << "%YAML:1.0\n";
  }
  r.overview_models.push_back({.file = "overview_0.yml", .distance = 1.353, .features = {}});
  r.overview_models.push_back(
      {.file = "overview_1.yml", .distance = 1.31, .features = {}, .on_edge = true});
  r.fine_models.push_back(
      {.file = "fine_0.yml",
       .distance = 0.4531,
       .features = {{.id = "bore", .offset_px = {0.25, -1.5}, .radius_px = 98.7},
                    {.id = "hole_0", .offset_px = {161.125, 3.0}, .radius_px = 23.2}},
       .part_in_camera = Eigen::Isometry3d(Eigen::Translation3d(0.01, -0.02, 0.4531) *
                                           Eigen::AngleAxisd(2.5, Eigen::Vector3d::UnitX()))});
  r.reference_pose.translate(Eigen::Vector3d(0.65, 0.01, 0.012));
  r.reference_pose.rotate(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  r.reference_flange.translate(Eigen::Vector3d(0.7, 0, 0.6));
  r.reference_flange.rotate(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
  r.fine_distance = 0.5765;
  cell::TaughtGrasp g;
  g.id = "hub_outside";
  g.tool_in_base = r.reference_pose * Eigen::Translation3d(0, 0, 0.032);
  g.opening = 0.08;
  g.symmetry_order = 5;
  r.grasps.push_back(g);
  return r;
}

std::string error_of(const cell::CellData& data, const std::string& part) {
  try {
    cell::read_registration(data, part);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError>";
}

TEST(CellData, RegistrationRoundTrips) {
  testkit::TempDir dir;
  const cell::CellData data(dir.path());
  const auto written = sample_registration(data);
  cell::write_registration(data, written);
  EXPECT_EQ(data.registered_parts(), std::vector<std::string>{"wheel_hub"});

  const auto read = cell::read_registration(data, "wheel_hub");
  EXPECT_EQ(read.part, "wheel_hub");
  ASSERT_EQ(read.fine_models.size(), 1u);
  EXPECT_EQ(read.fine_models[0].file, "fine_0.yml");
  EXPECT_DOUBLE_EQ(read.fine_models[0].distance, 0.4531);
  ASSERT_EQ(read.fine_models[0].features.size(), 2u);
  EXPECT_EQ(read.fine_models[0].features[1].id, "hole_0");
  EXPECT_DOUBLE_EQ(read.fine_models[0].features[1].offset_px.x(), 161.125);
  EXPECT_DOUBLE_EQ(read.fine_models[0].features[0].radius_px, 98.7);
  ASSERT_TRUE(read.fine_models[0].part_in_camera);
  EXPECT_TRUE(
      read.fine_models[0].part_in_camera->isApprox(*written.fine_models[0].part_in_camera, 1e-12));
  ASSERT_EQ(read.overview_models.size(), 2u);
  EXPECT_TRUE(read.overview_models[0].features.empty());
  EXPECT_FALSE(read.overview_models[0].part_in_camera) << "optional: files before it have none";
  EXPECT_FALSE(read.overview_models[0].on_edge) << "optional: a part lying on a face";
  EXPECT_TRUE(read.overview_models[1].on_edge);
  EXPECT_TRUE(read.reference_pose.isApprox(written.reference_pose, 1e-12));
  EXPECT_TRUE(read.reference_flange.isApprox(written.reference_flange, 1e-12));
  EXPECT_EQ(read.fine_distance, written.fine_distance);
  ASSERT_EQ(read.grasps.size(), 1u);
  EXPECT_EQ(read.grasps[0].id, "hub_outside");
  EXPECT_EQ(read.grasps[0].symmetry_order, 5);
  EXPECT_DOUBLE_EQ(read.grasps[0].opening, 0.08);
  EXPECT_TRUE(read.grasps[0].tool_in_base.isApprox(written.grasps[0].tool_in_base, 1e-12));

  auto older = written;
  older.fine_distance.reset();
  cell::write_registration(data, older);
  EXPECT_FALSE(cell::read_registration(data, "wheel_hub").fine_distance)
      << "optional: files before it have none";
}

TEST(CellData, MissingRegistrationNamesTheFileAndTheRemedy) {
  testkit::TempDir dir;
  const cell::CellData data(dir.path());
  const auto e = error_of(data, "brake_disc");
  EXPECT_NE(e.find("parts/brake_disc/registration.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("binpick cell prepare"), std::string::npos) << e;
  EXPECT_TRUE(data.registered_parts().empty());
}

TEST(CellData, MissingModelFileIsAnError) {
  testkit::TempDir dir;
  const cell::CellData data(dir.path());
  cell::write_registration(data, sample_registration(data));
  std::filesystem::remove(data.part_folder("wheel_hub") / "fine_0.yml");
  const auto e = error_of(data, "wheel_hub");
  EXPECT_NE(e.find("fine_models"), std::string::npos) << e;
  EXPECT_NE(e.find("fine_0.yml does not exist"), std::string::npos) << e;
}

TEST(CellData, WrongVersionAndWrongPartAreErrors) {
  testkit::TempDir dir;
  const cell::CellData data(dir.path());
  cell::write_registration(data, sample_registration(data));
  const auto path = data.registration_file("wheel_hub");
  std::ifstream in(path);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  const auto at = text.find("version: 1");
  ASSERT_NE(at, std::string::npos);
  std::ofstream(path) << std::string(text).replace(at, 10, "version: 7");
  EXPECT_NE(error_of(data, "wheel_hub").find("expected version 1, got 7"), std::string::npos);

  std::filesystem::create_directories(data.part_folder("brake_disc"));
  std::filesystem::copy(data.part_folder("wheel_hub") / "fine_0.yml",
                        data.part_folder("brake_disc") / "fine_0.yml");
  std::filesystem::copy(data.part_folder("wheel_hub") / "overview_0.yml",
                        data.part_folder("brake_disc") / "overview_0.yml");
  std::ofstream(data.registration_file("brake_disc")) << text;
  EXPECT_NE(error_of(data, "brake_disc").find("registers part 'wheel_hub', expected 'brake_disc'"),
            std::string::npos)
      << error_of(data, "brake_disc");
}

}  // namespace
