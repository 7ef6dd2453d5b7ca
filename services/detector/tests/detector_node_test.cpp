// The detector node over the real bus with a fake camera peer: it publishes overview
// StereoFrames (a rendered pile, an empty bin, failed and garbage frames) and reads the
// Candidates replies.
#include "detector_node.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "binpick/geometry/pose.hpp"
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

  const int domain = testkit::next_domain();
  service::CommonOptions options;
  options.domain = domain;
  service::Runtime runtime({.program = "binpick-detector", .service = "detector", .version = "t"},
                           options, cell.config, testkit::qos_config());
  detector::DetectorNode node(
      runtime,
      detector::CandidateDetector({cell.hub_model()}, cell.calibrated_camera(), cell.config.bin));

  bus::Participant peer({.domain_id = domain, .name = "fake-camera", .qos = testkit::qos_config()});
  bus::Publisher<msg::StereoFrame> camera(peer, bus::topics::stereo_frame);
  bus::Subscriber<msg::Candidates> replies(peer, bus::topics::candidates);
  ASSERT_TRUE(replies.wait_for_matched(1, 10s));
  for (auto deadline = Clock::now() + 10s; camera.matched() < 1 && Clock::now() < deadline;) {
    std::this_thread::sleep_for(10ms);
  }

  auto frame = [&](std::uint64_t id, const cv::Mat& image) {
    msg::StereoFrame f;
    f.header = {.cell_id = "cell-1", .source = "fake-camera", .request_id = id};
    f.purpose = msg::CapturePurpose::overview;
    f.flange_pose = geometry::to_msg(cell.flange);
    f.left = to_image(image);
    return f;
  };
  // Written again every second, as the camera answers a resent request (same id).
  auto ask = [&](const msg::StereoFrame& f, std::chrono::milliseconds wait = 20s) {
    const auto deadline = Clock::now() + wait;
    for (auto resend = Clock::now(); Clock::now() < deadline;) {
      if (Clock::now() >= resend) {
        EXPECT_TRUE(camera.write(f));
        resend += 1s;
      }
      replies.wait_for_data(20ms);
      for (auto& r : replies.take()) {
        if (r.header.request_id == f.header.request_id) return std::optional(r);
      }
    }
    return std::optional<msg::Candidates>();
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

}  // namespace
