// The pose estimator node over the real bus with a fake camera peer: a cell folder registered
// from a rendered reference part (calibration files, registration, model), fine frames of a
// rendered hub, and the frames a camera may send that cannot be measured.
#include "pose_estimator_node.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <thread>

#include "../../../common/pose/tests/rendered_cell.hpp"
#include "binpick/calib/calib_io.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

msg::Image to_image(const cv::Mat& grey) {
  msg::Image image;
  image.width = static_cast<std::uint32_t>(grey.cols);
  image.height = static_cast<std::uint32_t>(grey.rows);
  image.step = image.width;
  image.data.assign(grey.datastart, grey.dataend);
  return image;
}

// What `binpick cell prepare` leaves: calibration files, the registration and its model.
void prepare(const cell::CellData& data, pose::test_cell::Cell& c) {
  const auto reference = pose::test_cell::on_floor(c, 0, 0, 31);
  const Eigen::Vector3d rough = reference * Eigen::Vector3d(-0.002, 0.003, 0);
  const auto view = c.render(c.flange_above(rough), {{&c.hub(), reference}}, 1);
  const auto fine = pose::register_fine_view(view, c.calibrated(), c.hub(), c.cell().bin.pose,
                                             rough, "fine_0.yml");
  ASSERT_TRUE(fine.ok) << fine.reason;
  std::filesystem::create_directories(data.stereo_file().parent_path());
  calib::StereoCalibration stereo;
  stereo.rig = c.calibrated();
  stereo.rig.left_in_flange = Eigen::Isometry3d::Identity();
  calib::write_stereo_file(data.stereo_file().string(), stereo);
  calib::HandEyeCalibration hand_eye;
  hand_eye.camera_in_flange = c.calibrated().left_in_flange;
  calib::write_hand_eye_file(data.hand_eye_file().string(), hand_eye, calib::HandEyeMethod::park);
  cell::PartRegistration r;
  r.part = "wheel_hub";
  r.fine_models = {fine.registered};
  r.reference_pose = fine.reference_pose;
  r.reference_flange = fine.reference_flange;
  const auto tilted = pose::tilted_fine_models(fine, view.left, 18, {0, 12, 24});
  for (const auto& t : tilted) r.fine_models.push_back(t.registered);
  cell::write_registration(data, r);
  vision::save_shape_model(fine.model, (data.part_folder("wheel_hub") / "fine_0.yml").string());
  for (const auto& t : tilted) {
    vision::save_shape_model(t.model, (data.part_folder("wheel_hub") / t.registered.file).string());
  }
}

TEST(LoadCellModels, AMissingFileIsAConfigErrorNamingIt) {
  const testkit::TempDir dir;
  const cell::CellData data(dir.path());
  try {
    pose_estimator::load_cell_models(data, {});
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("stereo.yaml"), std::string::npos) << e.what();
  }
}

TEST(PoseEstimatorNode, AnswersFineFramesAndRejectsBadOnes) {
  const testkit::TempDir dir;
  const cell::CellData data(dir.path());
  pose::test_cell::Cell c;
  prepare(data, c);
  if (HasFatalFailure()) return;

  // A broken model file is named at start-up.
  {
    const auto model = data.part_folder("wheel_hub") / "fine_0.yml";
    const auto good = model.string() + ".good";
    std::filesystem::copy_file(model, good);
    std::ofstream(model) << "not a model\n";
    try {
      pose_estimator::load_cell_models(data, {});
      ADD_FAILURE() << "no error for a broken model";
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("fine_0.yml"), std::string::npos) << e.what();
    }
    std::filesystem::rename(good, model);
  }

  // The fine views' surface is searched either side of the fine models' distances, unless
  // the settings give the range.
  {
    const auto r = cell::read_registration(data, "wheel_hub");
    const auto [nearest, farthest] =
        std::minmax_element(r.fine_models.begin(), r.fine_models.end(),
                            [](const auto& a, const auto& b) { return a.distance < b.distance; });
    const auto models = pose_estimator::load_cell_models(data, {});
    ASSERT_TRUE(models.surface);
    EXPECT_DOUBLE_EQ(models.surface->options().min_depth,
                     nearest->distance - pose_estimator::kSurfaceDepthMargin);
    EXPECT_DOUBLE_EQ(models.surface->options().max_depth,
                     farthest->distance + pose_estimator::kSurfaceDepthMargin);
    pose_estimator::NodeSettings set;
    set.surface->min_depth = 0.3;
    set.surface->max_depth = 1.1;
    EXPECT_DOUBLE_EQ(pose_estimator::load_cell_models(data, set).surface->options().max_depth, 1.1);
  }

  const int domain = testkit::next_domain();
  service::CommonOptions options;
  options.domain = domain;
  service::Runtime runtime(
      {.program = "binpick-pose-estimator", .service = "pose-estimator", .version = "t"}, options,
      cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml"), testkit::qos_config());
  pose_estimator::PoseEstimatorNode node(runtime, pose_estimator::load_cell_models(data, {}), {});

  bus::Participant peer({.domain_id = domain, .name = "peers", .qos = testkit::qos_config()});
  bus::Publisher<msg::StereoFrame> camera(peer, bus::topics::stereo_frame);
  bus::Subscriber<msg::PoseEstimate> estimates(peer, bus::topics::pose_estimate);
  ASSERT_TRUE(estimates.wait_for_matched(1, 10s));
  for (auto deadline = std::chrono::steady_clock::now() + 10s;
       camera.matched() < 1 && std::chrono::steady_clock::now() < deadline;) {
    std::this_thread::sleep_for(10ms);
  }

  // A tilted hub with a neighbour; the hint is the detector's, some millimetres off.
  const Eigen::Isometry3d truth =
      c.cell().bin.pose * Eigen::Translation3d(0.04, -0.03, 0.012) *
      Eigen::AngleAxisd(8 * pose::test_cell::kDeg, Eigen::Vector3d(0.6, 0.8, 0)) *
      Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d hint = truth.translation() + Eigen::Vector3d(0.004, 0.005, -0.012);
  const auto flange = c.flange_above(hint);
  const auto view = c.render(
      flange, {{&c.hub(), truth}, {&c.hub(), pose::test_cell::on_floor(c, 0.18, -0.02, 0.3)}}, 7);
  msg::StereoFrame fine;
  fine.header = {.cell_id = "cell-1", .source = "fake-camera", .request_id = 0};
  fine.purpose = msg::CapturePurpose::fine;
  fine.hint = {.candidate_id = 4, .part = "wheel_hub", .position = {hint.x(), hint.y(), hint.z()}};
  fine.flange_pose = geometry::to_msg(flange);
  fine.left = to_image(view.left);
  fine.right = to_image(view.right);

  auto ask = [&](msg::StereoFrame frame, std::uint64_t id) {
    frame.header.request_id = id;
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    auto resend = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() < deadline) {
      // Resent with the same id, as the camera answers a resent request: the reply is cached.
      if (std::chrono::steady_clock::now() >= resend) {
        EXPECT_TRUE(camera.write(frame));
        resend += 2s;
      }
      estimates.wait_for_data(50ms);
      for (auto& e : estimates.take()) {
        if (e.header.request_id == id) return e;
      }
    }
    ADD_FAILURE() << "no PoseEstimate for request " << id;
    return msg::PoseEstimate{};
  };

  // An overview and another cell's fine frame get no reply; the next fine frame does.
  auto overview = fine;
  overview.purpose = msg::CapturePurpose::overview;
  overview.header.request_id = 10;
  ASSERT_TRUE(camera.write(overview));
  auto other_cell = fine;
  other_cell.header.cell_id = "cell-2";
  other_cell.header.request_id = 11;
  ASSERT_TRUE(camera.write(other_cell));

  const auto ok = ask(fine, 12);
  ASSERT_EQ(ok.status, msg::Status::ok) << ok.reason;
  EXPECT_EQ(ok.part, "wheel_hub");
  EXPECT_EQ(ok.candidate_id, 4u);
  EXPECT_EQ(ok.header.source, "pose-estimator-1");
  EXPECT_GE(ok.features.size(), 3u);
  const auto estimated = geometry::from_msg(ok.pose);
  EXPECT_LT((estimated.translation() - truth.translation()).norm(), 1e-3);
  EXPECT_LT(pose::test_cell::rotation_error_deg(truth, estimated, 5), 0.5);
  EXPECT_LT(ok.distance_residual, 2e-3);
  // Triangulated features in the base frame, where the truth has one (up to the part's
  // 5-fold symmetry: the identities may be turned by whole steps).
  for (const auto& f : ok.features) {
    const Eigen::Vector3d p(f.position.x, f.position.y, f.position.z);
    double nearest = 1;
    for (int k = 0; k < 5; ++k) {
      const Eigen::Isometry3d turned =
          truth * Eigen::AngleAxisd(2 * std::numbers::pi * k / 5, Eigen::Vector3d::UnitZ());
      nearest =
          std::min(nearest, (p - turned * c.hub().part.features[f.feature_id].position).norm());
    }
    EXPECT_LT(nearest, 1e-3) << f.feature_id;
  }
  for (const auto& e : estimates.take()) {
    EXPECT_EQ(e.header.request_id, 12u) << "a reply to an overview or another cell's frame";
  }

  // The same request id again: the same reply, stamp and all.
  EXPECT_EQ(ask(fine, 12), ok);

  auto failed_frame = fine;
  failed_frame.status = msg::Status::failed;
  failed_frame.reason = "the robot is moving";
  failed_frame.left = {};
  failed_frame.right = {};
  const auto rejected = ask(failed_frame, 13);
  EXPECT_EQ(rejected.status, msg::Status::rejected);
  EXPECT_NE(rejected.reason.find("the robot is moving"), std::string::npos) << rejected.reason;

  auto truncated = fine;
  truncated.right.data.resize(100);
  const auto bad = ask(truncated, 14);
  EXPECT_EQ(bad.status, msg::Status::rejected);
  EXPECT_EQ(bad.reason.rfind("right image: ", 0), 0u) << bad.reason;

  auto unknown = fine;
  unknown.hint.part = "gear";
  EXPECT_EQ(ask(unknown, 15).status, msg::Status::rejected);

  // Nothing at the hint: the search fails with its reason, and the node stays up.
  const Eigen::Vector3d empty_at = c.cell().bin.pose * Eigen::Vector3d(-0.15, 0.12, 0);
  const auto empty_flange = c.flange_above(empty_at);
  const auto empty_view = c.render(empty_flange, {}, 9);
  auto absent = fine;
  absent.hint.position = {empty_at.x(), empty_at.y(), empty_at.z()};
  absent.flange_pose = geometry::to_msg(empty_flange);
  absent.left = to_image(empty_view.left);
  absent.right = to_image(empty_view.right);
  const auto not_found = ask(absent, 16);
  EXPECT_EQ(not_found.status, msg::Status::failed);
  EXPECT_EQ(not_found.reason, "part not found in left image");
  EXPECT_EQ(ask(fine, 17).status, msg::Status::ok);
}

}  // namespace
