// The detector node over the real bus with a fake camera peer: it publishes overview
// StereoFrames (a rendered pile, an empty bin, failed and garbage frames) and reads the
// Candidates replies.
#include "detector_node.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <optional>
#include <thread>

#include "binpick/geometry/pose.hpp"
#include "binpick/render/cell_scene.hpp"
#include "binpick/testing/env.hpp"
#include "reference_cell.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

msg::Image to_image(const cv::Mat& grey) {
  msg::Image image;
  image.width = static_cast<std::uint32_t>(grey.cols);
  image.height = static_cast<std::uint32_t>(grey.rows);
  image.step = image.width;
  image.encoding = msg::ImageEncoding::mono8;
  image.data.assign(grey.datastart, grey.dataend);
  return image;
}

// The node on the real bus, with a fake camera that writes overview frames and reads the
// Candidates.
struct NodeOnTheBus {
  explicit NodeOnTheBus(std::optional<detector::OverviewSurface> surface = std::nullopt)
      : domain(testkit::next_domain()),
        runtime(
            {.program = "binpick-detector", .service = "detector", .version = "t"},
            [this] {
              service::CommonOptions o;
              o.domain = domain;
              return o;
            }(),
            cell.config, testkit::qos_config()),
        node(runtime,
             detector::CandidateDetector({cell.hub_model()}, cell.calibrated_camera(),
                                         cell.config.bin),
             {}, std::move(surface)),
        peer({.domain_id = domain, .name = "fake-camera", .qos = testkit::qos_config()}),
        camera(peer, bus::topics::stereo_frame),
        replies(peer, bus::topics::candidates) {
    EXPECT_TRUE(replies.wait_for_matched(1, 10s));
    for (auto deadline = Clock::now() + 10s; camera.matched() < 1 && Clock::now() < deadline;) {
      std::this_thread::sleep_for(10ms);
    }
  }

  // An overview frame of the left image `image` (and `right`, if any) at the cell's flange.
  msg::StereoFrame frame(std::uint64_t id, const cv::Mat& image, const cv::Mat& right = {}) const {
    msg::StereoFrame f;
    f.header = {.cell_id = "cell-1", .source = "fake-camera", .request_id = id};
    f.purpose = msg::CapturePurpose::overview;
    f.flange_pose = geometry::to_msg(cell.flange);
    f.left = to_image(image);
    if (!right.empty()) f.right = to_image(right);
    return f;
  }

  // Written again every second, as the camera answers a resent request (same id).
  std::optional<msg::Candidates> ask(const msg::StereoFrame& f,
                                     std::chrono::milliseconds wait = 20s) {
    const auto deadline = Clock::now() + wait;
    for (auto resend = Clock::now(); Clock::now() < deadline;) {
      if (Clock::now() >= resend) {
        EXPECT_TRUE(camera.write(f));
        resend += 1s;
      }
      replies.wait_for_data(20ms);
      for (auto& r : replies.take()) {
        if (r.header.request_id == f.header.request_id) return r;
      }
    }
    return std::nullopt;
  }

  detector::testing::ReferenceCell& cell = detector::testing::reference_cell();
  int domain;
  service::Runtime runtime;
  detector::DetectorNode node;
  bus::Participant peer;
  bus::Publisher<msg::StereoFrame> camera;
  bus::Subscriber<msg::Candidates> replies;
};

TEST(GreyImage, TakesMono8AndBgr8AndRefusesWhatDoesNotFit) {
  const cv::Mat grey(4, 6, CV_8UC1, cv::Scalar(77));
  auto image = to_image(grey);
  EXPECT_EQ(cv::countNonZero(detector::grey_image(image) != grey), 0);
  image.encoding = msg::ImageEncoding::bgr8;
  EXPECT_THROW(detector::grey_image(image), detector::DetectError) << "3 bytes a pixel";
  image.step = 18;
  image.data.assign(4 * 18, 77);
  EXPECT_EQ(cv::countNonZero(detector::grey_image(image) != grey), 0);
  image.encoding = msg::ImageEncoding::mono16;
  EXPECT_THROW(detector::grey_image(image), detector::DetectError);
  EXPECT_THROW(detector::grey_image(msg::Image{}), detector::DetectError);
}

TEST(DetectorNode, AnswersOverviewFramesWithCandidatesAndFailuresWithReasons) {
  auto& cell = detector::testing::reference_cell();
  scenes::BinSceneSpec spec;
  spec.seed = 3;
  spec.part_index = 0;
  spec.part_count = 8;
  const auto pile = cell.generator.bin_scene(spec);
  const auto empty = cell.generator.render_parts(0, {}, {});

  NodeOnTheBus bus;
  const auto frame = [&](std::uint64_t id, const cv::Mat& image) { return bus.frame(id, image); };
  const auto ask = [&](const msg::StereoFrame& f, std::chrono::milliseconds wait = 20s) {
    return bus.ask(f, wait);
  };

  const auto found = ask(frame(1, pile.view.grey));
  ASSERT_TRUE(found) << "no reply to request 1";
  EXPECT_EQ(found->status, msg::Status::ok) << found->reason;
  EXPECT_EQ(found->header.cell_id, "cell-1");
  EXPECT_EQ(found->header.source, "detector-1");
  EXPECT_GE(found->items.size(), 3u) << "a pile of 8 hubs";
  for (const auto& c : found->items) EXPECT_EQ(c.part, "wheel_hub");

  auto failed_frame = frame(2, pile.view.grey);
  failed_frame.status = msg::Status::failed;
  failed_frame.reason = "the robot is moving";
  failed_frame.left = {};
  const auto failed = ask(failed_frame);
  ASSERT_TRUE(failed);
  EXPECT_EQ(failed->status, msg::Status::failed);
  EXPECT_NE(failed->reason.find("the robot is moving"), std::string::npos) << failed->reason;
  EXPECT_TRUE(failed->items.empty());

  // The same request again: the same reply (not a second detection: the same stamp).
  const auto again = ask(frame(1, empty.view.grey));
  ASSERT_TRUE(again);
  EXPECT_EQ(*again, *found);

  auto garbage = frame(3, pile.view.grey);
  garbage.left.data.resize(1000);
  const auto short_image = ask(garbage);
  ASSERT_TRUE(short_image);
  EXPECT_EQ(short_image->status, msg::Status::failed);
  EXPECT_NE(short_image->reason.find("1000 bytes"), std::string::npos) << short_image->reason;
  auto deep = frame(4, pile.view.grey);
  deep.left.encoding = msg::ImageEncoding::mono16;
  const auto odd = ask(deep);
  ASSERT_TRUE(odd);
  EXPECT_EQ(odd->status, msg::Status::failed);
  EXPECT_NE(odd->reason.find("encoding"), std::string::npos) << odd->reason;

  // Still up: the empty bin is OK with no candidates (the sequencer's "bin empty").
  const auto none = ask(frame(5, empty.view.grey));
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, msg::Status::ok) << none->reason;
  EXPECT_TRUE(none->items.empty()) << none->items.size() << " candidates on the empty bin";

  // Fine frames and other cells' frames are not the detector's.
  auto fine = frame(6, pile.view.grey);
  fine.purpose = msg::CapturePurpose::fine;
  EXPECT_FALSE(ask(fine, 1500ms));
  auto other = frame(7, pile.view.grey);
  other.header.cell_id = "cell-2";
  EXPECT_FALSE(ask(other, 1500ms));
}

// An overview pair with its right image: the Candidates also carry the bin's surface, scored
// here against the renderer's exact depth; a frame without a usable right image still gets
// its candidates, without a surface.
TEST(DetectorNode, OverviewPairsAlsoCarryTheBinsSurface) {
  auto& cell = detector::testing::reference_cell();
  scenes::BinSceneSpec spec;
  spec.seed = 3;
  spec.part_count = 8;
  const auto pile = cell.generator.bin_scene(spec);
  const auto& hub = cell.generator.parts()[0];
  render::CellScene scene(cell.config);
  auto meshes = scene.bin();
  for (const auto& p : pile.parts) {
    meshes.push_back({&hub.mesh, p.pose, p.render_id, hub.part.look.albedo});
  }
  render::Renderer renderer;
  // At about the exposure binpick cell prepare sets (its top faces do not clip).
  const auto pair = scene.render_stereo(renderer, cell.rig, cell.flange, meshes, hub.part.look, 11,
                                        {}, true, 0.6);

  NodeOnTheBus bus(detector::OverviewSurface{
      vision::SurfaceMeasurer(cell.rig, detector::with_cell_depth_range(
                                            detector::overview_surface_options(), cell.config)),
      cell.rig.left_in_flange});
  const auto ask = [&](std::uint64_t id, const cv::Mat& right) {
    const auto reply = bus.ask(bus.frame(id, pair.left, right));
    EXPECT_TRUE(reply) << "no reply to request " << id;
    return reply.value_or(msg::Candidates{});
  };

  const auto both = ask(1, pair.right);
  EXPECT_EQ(both.status, msg::Status::ok) << both.reason;
  EXPECT_GE(both.items.size(), 3u);
  // Scored against the left camera's exact depth where each point projects: on a part, and
  // nearer than every surface within 8 px (~7 mm; block matching widens edges by as much), a
  // phantom the gripper would avoid for nothing.
  const cv::Mat& depth = pile.view.depth_m;
  const Eigen::Isometry3d to_left = (cell.flange * cell.rig.left_in_flange).inverse();
  int on_parts = 0, phantoms = 0;
  for (const auto& p : both.surface) {
    const Eigen::Vector3d c = to_left * Eigen::Vector3d(p.x, p.y, p.z);
    const Eigen::Vector2d px = geometry::project(cell.rig.left, c);
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
    const double truth = depth.at<float>(v, u);
    if (std::abs(c.z() - truth) <= 0.01 &&
        pile.view.ids.at<std::uint16_t>(v, u) != render::bin_render_id) {
      ++on_parts;
    }
    const cv::Rect around = cv::Rect(u - 8, v - 8, 17, 17) & cv::Rect(0, 0, depth.cols, depth.rows);
    double nearest = 0;
    cv::minMaxLoc(depth(around), &nearest);
    if (c.z() < nearest - 0.015) ++phantoms;
  }
  const auto n = static_cast<int>(both.surface.size());
  std::cout << n << " surface points: " << on_parts << " within 10 mm on the parts, " << phantoms
            << " over 15 mm nearer than any surface around\n";
  EXPECT_GT(n, 1000);
  EXPECT_GT(on_parts, 400);
  EXPECT_LT(phantoms, 0.08 * n);

  const auto left_only = ask(2, {});
  EXPECT_EQ(left_only.status, msg::Status::ok) << left_only.reason;
  EXPECT_EQ(left_only.items.size(), both.items.size());
  EXPECT_TRUE(left_only.surface.empty());
  const auto small_right = ask(3, cv::Mat(240, 320, CV_8UC1, cv::Scalar(90)));
  EXPECT_EQ(small_right.status, msg::Status::ok) << small_right.reason;
  EXPECT_EQ(small_right.items.size(), both.items.size());
  EXPECT_TRUE(small_right.surface.empty());
}

}  // namespace
