#include "cell_prepare.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "binpick/calib/calib_io.hpp"
#include "binpick/calib/calibration.hpp"
#include "binpick/calib/exposure.hpp"
#include "binpick/calib/hand_eye.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/log/log.hpp"
#include "binpick/pose/edge_stance.hpp"
#include "binpick/pose/part_pose.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/vision/shape_model.hpp"
#include "cell_processes.hpp"

namespace binpick::cli {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
constexpr double kDeg = std::numbers::pi / 180;
// Calibration targets are matte: they are taken at the camera's base exposure, and so is the
// first look for a part; the part's own exposure is measured on it (settle_exposure).
constexpr double kBaseExposure = 1;

// The preparation could not be done (a process, a motion, a capture or a calibration failed):
// one line, exit code 1.
class PrepareError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The gateway refused a move (outside its workspace or limits): nothing moved.
class MoveRefused : public PrepareError {
 public:
  using PrepareError::PrepareError;
};

[[noreturn]] void usage_error(const std::string& problem) {
  config::usage_error("binpick", problem);
}

struct Options {
  std::string cell_file = config::default_config_path("cell.yaml");
  std::string data_dir;  // empty: the cell file's data_folder
  std::vector<std::string> parts = {"wheel_hub"};
  int domain = 0;
  std::string json_path;
  // The default board: 88 corners over much of the image. A 9x6 board of 10 mm left the
  // principal point unobservable to +-4 px here (the fit's RMS did not change with it).
  calib::BoardSpec board{11, 8, 0.012};
  int stations = 33;
  bool calibrate = true;
  double time_scale = 20;
  std::uint64_t seed = 1;
  std::string process_log_level = "warn";
};

cv::Mat grey(const msg::Image& image) {
  if (image.encoding != msg::ImageEncoding::mono8 || image.width == 0 ||
      image.data.size() < static_cast<std::size_t>(image.step) * image.height) {
    throw PrepareError("the camera sent an image that is not 8-bit grey");
  }
  return cv::Mat(static_cast<int>(image.height), static_cast<int>(image.width), CV_8UC1,
                 const_cast<std::uint8_t*>(image.data.data()), image.step)
      .clone();
}

std::string seconds_since(Clock::time_point start) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1)
    << std::chrono::duration<double>(Clock::now() - start).count() << " s";
  return s.str();
}

// The robot and the camera over the bus, as every service reaches them: RobotCommand ->
// RobotCommandResult, CaptureRequest -> StereoFrame, each with its own request id.
class CellClient {
 public:
  CellClient(int domain, std::string cell_id)
      : cell_id_(std::move(cell_id)),
        participant_({.domain_id = domain,
                      .name = "binpick-cell-prepare",
                      .qos = bus::load_qos_config(bus::default_qos_path())}),
        commands_(participant_, bus::topics::robot_command),
        results_(participant_, bus::topics::robot_command_result),
        states_(participant_, bus::topics::robot_state),
        requests_(participant_, bus::topics::capture_request),
        frames_(participant_, bus::topics::stereo_frame),
        // Ids unique across runs, so that no service's reply cache answers an old request.
        next_id_(
            static_cast<std::uint64_t>(std::chrono::system_clock::now().time_since_epoch() / 1ms)
            << 8) {}

  // A RobotState of a gateway connected to its controller, without fault. States of a gateway
  // stopped before are dropped first.
  void wait_for_robot(std::chrono::seconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      states_.wait_for_data(100ms);
      for (const auto& s : states_.take()) {
        if (s.cell_id == cell_id_ && s.connected && !s.fault) return;
      }
    }
    throw PrepareError("the robot gateway did not connect to binpick-sim within " +
                       std::to_string(timeout.count()) + " s");
  }
  void forget_robot() { states_.take(); }

  // Waits (briefly) for a RobotState at rest after a move: the camera refuses to take a frame
  // while the latest state it has says moving.
  void settle() {
    for (const auto deadline = Clock::now() + 2s; Clock::now() < deadline;) {
      states_.wait_for_data(20ms);
      for (const auto& s : states_.take()) {
        if (s.cell_id == cell_id_ && !s.moving) return;
      }
    }
  }

  // A linear move of the flange; the pose it ended at. Resent with the same id until
  // answered: the gateway moves an id once.
  Eigen::Isometry3d move(const Eigen::Isometry3d& flange, const std::string& what) {
    msg::RobotCommand command;
    command.header = header();
    command.kind = msg::RobotCommandKind::move;
    command.waypoints.push_back({.kind = msg::WaypointKind::via,
                                 .flange_pose = geometry::to_msg(flange),
                                 .gripper = msg::GripperAction::none,
                                 .gripper_opening = 0,
                                 .speed = 0.5});
    states_.take();  // so that settle() sees states from after the move
    const auto deadline = Clock::now() + 60s;
    while (Clock::now() < deadline) {
      commands_.write(command);
      for (const auto resend = Clock::now() + 5s; Clock::now() < resend;) {
        results_.wait_for_data(20ms);
        for (const auto& r : results_.take()) {
          if (r.header.request_id != command.header.request_id) continue;
          if (r.status == msg::Status::rejected) {
            throw MoveRefused("the move to " + what + " was refused: " + r.reason);
          }
          if (r.status != msg::Status::ok) {
            throw PrepareError("the move to " + what + " failed: " + r.reason);
          }
          settle();
          return geometry::from_msg(r.flange_pose);
        }
      }
    }
    throw PrepareError("no answer from the robot gateway to the move to " + what + " in 60 s");
  }

  // A frame of `purpose` at `exposure` (a multiple of the camera's base), asked again (with a
  // new id) while the camera cannot take it yet.
  msg::StereoFrame capture(msg::CapturePurpose purpose, double exposure) {
    msg::CaptureRequest request;
    request.purpose = purpose;
    request.exposure = exposure;
    std::string reason = "no answer";
    const auto deadline = Clock::now() + 60s;
    while (Clock::now() < deadline) {
      request.header = header();
      requests_.write(request);
      bool answered = false;
      for (const auto give_up = Clock::now() + 10s; !answered && Clock::now() < give_up;) {
        frames_.wait_for_data(20ms);
        for (auto& f : frames_.take()) {
          if (f.header.request_id != request.header.request_id) continue;
          if (f.status == msg::Status::ok) return f;
          reason = f.reason;
          answered = true;
        }
      }
      std::this_thread::sleep_for(200ms);
    }
    throw PrepareError("the camera gave no frame in 60 s: " + reason);
  }

 private:
  msg::Header header() {
    return {.cell_id = cell_id_,
            .source = "binpick-cell-prepare",
            .request_id = next_id_++,
            .stamp_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::system_clock::now().time_since_epoch())
                            .count()};
  }

  std::string cell_id_;
  bus::Participant participant_;
  bus::Publisher<msg::RobotCommand> commands_;
  bus::Subscriber<msg::RobotCommandResult> results_;
  bus::Subscriber<msg::RobotState> states_;
  bus::Publisher<msg::CaptureRequest> requests_;
  bus::Subscriber<msg::StereoFrame> frames_;
  std::uint64_t next_id_;
};

// The simulated cell of one scene, and the client connected to it once the robot is.
class Scene {
 public:
  Scene(CellClient& client, const Options& o, const std::filesystem::path& work_dir,
        std::vector<std::string> sim_args) {
    client.forget_robot();
    sim_args.insert(sim_args.end(), {"--time-scale", std::to_string(o.time_scale), "--seed",
                                     std::to_string(o.seed)});
    std::filesystem::create_directories(work_dir);
    try {
      cell_.emplace(SimCellOptions{.cell_file = o.cell_file,
                                   .domain = o.domain,
                                   .sim_args = sim_args,
                                   .work_dir = work_dir,
                                   .log_level = o.process_log_level});
    } catch (const std::runtime_error& e) {
      throw PrepareError(e.what());
    }
    client.wait_for_robot(60s);
  }

 private:
  std::optional<SimCell> cell_;
};

// ---------------------------------------------------------------------------------------
// Calibration

// A camera pose looking at `target` from `distance` along `towards_camera` (unit), its image
// y axis along `image_y` as far as it is across the view, then turned by `roll` about the
// optical axis.
Eigen::Isometry3d look_at(const Eigen::Vector3d& target, const Eigen::Vector3d& towards_camera,
                          double distance, const Eigen::Vector3d& image_y, double roll) {
  const Eigen::Vector3d z = -towards_camera.normalized();
  const Eigen::Vector3d y = (image_y - image_y.dot(z) * z).normalized();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = y.cross(z);
  pose.linear().col(1) = y;
  pose.linear().col(2) = z;
  pose.linear() = pose.linear() * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).matrix();
  pose.translation() = target + distance * towards_camera.normalized();
  return pose;
}

// The left camera of a rig whose centre (midway between the cameras) is at `centre`, both
// cameras looking as it does: the target then lies in the middle of both images.
Eigen::Isometry3d left_of_centre(const Eigen::Isometry3d& centre, const geometry::StereoRig& rig) {
  return centre * Eigen::Translation3d(-rig.right_in_left.translation() / 2);
}

// A calibration station: a camera looking at the board's centre (plus a small offset in the
// board plane) from `distance` at `tilt` from the board's normal, in the direction `azimuth`
// (in the bin's xy plane), turned by `roll` about its axis. `eye` is the camera aimed: the
// rig's centre (the board in the middle of both images: a stereo pair), or the left or right
// camera alone, with the board shifted off its image centre by `shift_px`, `shift_y_px`.
enum class Eye { centre, left, right };
struct Station {
  double tilt_deg, azimuth_deg, roll_deg, distance_m;
  Eye eye = Eye::centre;
  double shift_px = 0;    // along the image's x
  double shift_y_px = 0;  // and y: the image corners
};

// Stereo pairs tilted up to 40 degrees in every direction (hand-eye needs rotations about
// different axes; the intrinsics want foreshortened boards) at 0.62-0.74 m, where the default
// 168 x 132 mm board is whole in both images of the 100 mm baseline (a steep one may lose it in
// one image: it still counts for the other camera and the hand-eye). With the board near the
// bin's centre, every flange pose of these and of calibration_stations() stays inside the
// default workspace of binpick-sim and the gateway (x <= 1 m: no steep tilt towards +x); one
// that does not is skipped. Rolls stay within 25 degrees so that the corner order is the same
// on every view.
constexpr Station kStereoStations[] = {
    {0, 0, 0, 0.62},      {25, 0, 15, 0.64},    {25, 60, -15, 0.64},  {25, 120, 15, 0.68},
    {25, 180, -15, 0.64}, {25, 240, 15, 0.68},  {25, 300, -15, 0.64}, {40, 50, -10, 0.66},
    {40, 100, 10, 0.70},  {40, 150, -10, 0.66}, {40, 200, 10, 0.70},  {40, 250, -10, 0.66},
    {40, 310, 10, 0.70},  {15, 45, 25, 0.74},   {15, 225, -25, 0.74},
};

// Then each camera alone, the board on a 3 x 3 grid over its image (its outer border and
// corners too, where the other camera does not see it), tilted 30 degrees in a direction
// that turns with the grid: a narrow lens's stereo pairs never reach the image borders,
// where distortion and focal length show.
std::vector<Station> calibration_stations() {
  std::vector<Station> out(std::begin(kStereoStations), std::end(kStereoStations));
  for (const auto& [eye, outer] : {std::pair{Eye::left, -1.0}, {Eye::right, 1.0}}) {
    int k = 0;
    for (const double dv : {-40.0, 0.0, 40.0}) {
      for (const double du : {-1.0, 0.0, 1.0}) {
        out.push_back({30, 45 + 90.0 * (k % 4), 0, 0.70, eye, 150 * du * outer, dv});
        ++k;
      }
    }
  }
  return out;
}
const int kMaxStations = static_cast<int>(calibration_stations().size());

// ViSP's vpPoseVector YAML, which `binpick calibrate hand-eye --poses` reads.
void write_visp_pose(const std::filesystem::path& path, const Eigen::Isometry3d& pose) {
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Vector3d r = calib::rotation_vector(pose.linear());
  std::ofstream out(path);
  out << std::setprecision(17) << "rows: 6\ncols: 1\ndata:\n";
  for (const double v : {t.x(), t.y(), t.z(), r.x(), r.y(), r.z()}) out << "  - [" << v << "]\n";
  if (!out) throw PrepareError(path.string() + ": cannot write");
}

json camera_json(const geometry::CameraModel& c) {
  return {{"fx", c.fx},
          {"fy", c.fy},
          {"cx", c.cx},
          {"cy", c.cy},
          {"dist", std::vector<double>(c.distortion.begin(), c.distortion.end())}};
}

json pose_json(const Eigen::Isometry3d& pose) {
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Vector3d r = calib::rotation_vector(pose.linear());
  return {{"t_m", {t.x(), t.y(), t.z()}}, {"rvec_rad", {r.x(), r.y(), r.z()}}};
}

void print_camera(const char* name, const geometry::CameraModel& c) {
  std::cout << "  " << name << ": fx " << c.fx << " fy " << c.fy << " cx " << c.cx << " cy " << c.cy
            << " px, k1 " << c.distortion[0] << "\n";
}

json calibrate(CellClient& client, const cell::CellConfig& cell, const Options& o,
               const cell::CellData& data, const std::filesystem::path& work_dir) {
  const auto start = Clock::now();
  std::cout << "calibration: binpick-sim --scene calibration (a " << o.board.inner_cols << "x"
            << o.board.inner_rows << " board of " << o.board.square_m * 1e3
            << " mm squares on the bin floor)" << std::endl;
  const Scene scene(client, o, work_dir / "calibration",
                    {"--scene", "calibration", "--target",
                     std::to_string(o.board.inner_cols) + "x" + std::to_string(o.board.inner_rows),
                     "--target-square", std::to_string(o.board.square_m * 1e3)});
  // Planning only: the nominal rig finds the board and aims the stations at it; what is
  // measured comes from the calibrations below.
  const auto& nominal = cell.nominal_rig;
  const Eigen::Isometry3d flange_to_left = nominal.left_in_flange.inverse();
  const Eigen::Matrix3d bin = cell.bin.pose.linear();

  // Where the board lies: one look from 0.9 m above the floor's centre.
  Eigen::Isometry3d search = cell::overview_camera_pose(cell);
  search.translation() = cell.bin.pose * Eigen::Vector3d(0, 0, 0.9);
  client.move(left_of_centre(search, nominal) * flange_to_left, "the target search pose");
  const auto first = client.capture(msg::CapturePurpose::calibration, kBaseExposure);
  const auto captures = data.root() / "calibration" / "captures";
  std::filesystem::create_directories(captures);
  const cv::Mat search_image = grey(first.left);
  cv::imwrite((captures / "search-left.png").string(), search_image);
  const auto found = calib::find_corners(search_image, o.board);
  if (!found) {
    throw PrepareError("no " + std::to_string(o.board.inner_cols) + "x" +
                       std::to_string(o.board.inner_rows) +
                       " chessboard seen from 0.9 m above the bin floor's centre (" +
                       (captures / "search-left.png").string() +
                       "): lay the target flat near the centre, or give its size with "
                       "--board/--square");
  }
  const Eigen::Isometry3d board_in_base = geometry::from_msg(first.flange_pose) *
                                          nominal.left_in_flange *
                                          calib::board_pose(*found, nominal.left, o.board);
  const Eigen::Vector3d board_centre =
      board_in_base * Eigen::Vector3d((o.board.inner_cols - 1) * o.board.square_m / 2,
                                      (o.board.inner_rows - 1) * o.board.square_m / 2, 0);
  std::cout << "  target found near (" << std::setprecision(3) << board_centre.transpose() * 1e3
            << ") mm" << std::endl;

  std::vector<std::vector<cv::Point2f>> left_corners, right_corners;
  std::vector<calib::HandEyeStation> hand_eye_stations;
  cv::Size image_size;
  const Eigen::Vector3d board_x = board_in_base.linear().col(0);
  const auto stations = calibration_stations();
  for (int i = 0; i < o.stations; ++i) {
    const Station& s = stations[static_cast<std::size_t>(i)];
    const double az = s.azimuth_deg * kDeg, tilt = s.tilt_deg * kDeg;
    const Eigen::Vector3d towards =
        bin * Eigen::Vector3d(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az),
                              std::cos(tilt));
    // A golden-angle spiral of aim points, up to 15 mm from the centre.
    const double spin = i * 2.39996;
    const Eigen::Vector3d aim =
        board_centre +
        bin * Eigen::Vector3d(
                  0.015 * std::sqrt(i / static_cast<double>(kMaxStations)) * std::cos(spin),
                  0.015 * std::sqrt(i / static_cast<double>(kMaxStations)) * std::sin(spin), 0);
    // The board's long side along the image's y: the cameras share more of their field
    // along y than along the baseline.
    Eigen::Isometry3d eye = look_at(aim, towards, s.distance_m, board_x, s.roll_deg * kDeg);
    // Moving the camera along its x by -d moves the board by d * f / distance in the image.
    eye = eye * Eigen::Translation3d(-s.shift_px * s.distance_m / nominal.left.fx,
                                     -s.shift_y_px * s.distance_m / nominal.left.fy, 0);
    const Eigen::Isometry3d left_camera =
        s.eye == Eye::centre ? left_of_centre(eye, nominal)
        : s.eye == Eye::left ? eye
                             : eye * Eigen::Translation3d(-nominal.right_in_left.translation());
    char name[32];
    std::snprintf(name, sizeof name, "station-%02d", i + 1);
    try {
      client.move(left_camera * flange_to_left, name);
    } catch (const MoveRefused& e) {
      // A board far from the bin's centre puts some stations out of reach.
      std::cout << "  " << name << ": skipped, " << e.what() << std::endl;
      continue;
    }
    const auto frame = client.capture(msg::CapturePurpose::calibration, kBaseExposure);
    const cv::Mat left = grey(frame.left), right = grey(frame.right);
    image_size = left.size();
    cv::imwrite((captures / (std::string(name) + "-left.png")).string(), left);
    cv::imwrite((captures / (std::string(name) + "-right.png")).string(), right);
    const Eigen::Isometry3d flange = geometry::from_msg(frame.flange_pose);
    write_visp_pose(captures / (std::string(name) + "-pose.yaml"), flange);
    auto l = calib::find_corners(left, o.board);
    auto r = calib::find_corners(right, o.board);
    std::cout << "  " << name << " (tilt " << s.tilt_deg << " deg, " << s.distance_m << " m"
              << (s.eye == Eye::left    ? ", left camera alone"
                  : s.eye == Eye::right ? ", right camera alone"
                                        : "")
              << "): board " << (l ? "found" : "NOT found") << " left, "
              << (r ? "found" : "NOT found") << " right" << std::endl;
    if (l) hand_eye_stations.push_back({flange, *l});
    left_corners.push_back(l ? std::move(*l) : std::vector<cv::Point2f>{});
    right_corners.push_back(r ? std::move(*r) : std::vector<cv::Point2f>{});
  }

  json report;
  try {
    const auto stereo =
        calib::calibrate_stereo(left_corners, right_corners, image_size, image_size, o.board);
    const double baseline_mm = stereo.rig.right_in_left.translation().norm() * 1e3;
    std::cout << std::fixed << std::setprecision(4) << "stereo: rms " << stereo.rms_px
              << " px over " << stereo.pairs.size() << " pairs (mono rms: left "
              << stereo.left.rms_px << " px, right " << stereo.right.rms_px << " px)\n";
    print_camera("left", stereo.rig.left);
    print_camera("right", stereo.rig.right);
    std::cout << "  baseline " << baseline_mm << " mm" << std::endl;
    calib::write_stereo_file(data.stereo_file().string(), stereo);

    const auto hand_eye = calib::calibrate_hand_eye(hand_eye_stations, stereo.rig.left, o.board);
    const Eigen::Vector3d t = hand_eye.camera_in_flange.translation() * 1e3;
    std::cout << "hand-eye (park, refined): left camera at (" << t.transpose()
              << ") mm in the flange; residual " << hand_eye.residual_mm << " mm "
              << hand_eye.residual_deg << " deg, reprojection " << hand_eye.reprojection_rms_px
              << " px over " << hand_eye.stations_used << " stations" << std::endl;
    calib::write_hand_eye_file(data.hand_eye_file().string(), hand_eye, calib::HandEyeMethod::park);
    std::cout << "wrote " << data.stereo_file().string() << " and " << data.hand_eye_file().string()
              << " (" << seconds_since(start) << ")" << std::defaultfloat << std::endl;
    report = {{"stations", o.stations},
              {"pairs_used", stereo.pairs.size()},
              {"stereo_rms_px", stereo.rms_px},
              {"left", camera_json(stereo.rig.left)},
              {"right", camera_json(stereo.rig.right)},
              {"right_in_left", pose_json(stereo.rig.right_in_left)},
              {"baseline_mm", baseline_mm},
              {"hand_eye",
               {{"camera_in_flange", pose_json(hand_eye.camera_in_flange)},
                {"stations_used", hand_eye.stations_used},
                {"residual_mm", hand_eye.residual_mm},
                {"residual_deg", hand_eye.residual_deg},
                {"reprojection_rms_px", hand_eye.reprojection_rms_px}}},
              {"seconds", std::chrono::duration<double>(Clock::now() - start).count()}};
  } catch (const calib::CalibrationError& e) {
    throw PrepareError(std::string("calibration: ") + e.what());
  }
  return report;
}

// ---------------------------------------------------------------------------------------
// Registration

// Where the reference part lies, roughly: the centre of the smallest rectangle around the
// biggest outline of edges on the bin floor in the overview image (the empty floor is
// smooth; its brightness varies with the light, so a grey threshold does not separate it from
// a bright part), back-projected to the plane halfway up the part: the middle of the part's
// bounding box, which register_fine_view's scan starts from (an outline's centroid lies
// ~25 mm towards a connecting rod's big eye). Only the calibrated rig and the cell's bin are
// used.
struct RoughPart {
  Eigen::Vector3d position;  // on the floor, base frame
  // The rectangle's shorter side on the floor (unit, base frame): the way a part tipped onto
  // its rim leans, or the opposite way.
  Eigen::Vector3d across;
};
std::optional<RoughPart> find_reference_part(const cv::Mat& image, const geometry::StereoRig& rig,
                                             const Eigen::Isometry3d& flange,
                                             const cell::CellConfig& cell, double part_height) {
  const Eigen::Isometry3d base_to_camera = (flange * rig.left_in_flange).inverse();
  std::vector<cv::Point> floor;
  for (const auto& [sx, sy] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
    const Eigen::Vector3d corner =
        cell.bin.pose *
        Eigen::Vector3d(sx * cell.bin.inner_size_x / 2, sy * cell.bin.inner_size_y / 2, 0);
    const Eigen::Vector2d px = geometry::project(rig.left, base_to_camera * corner);
    floor.emplace_back(static_cast<int>(std::lround(px.x())),
                       static_cast<int>(std::lround(px.y())));
  }
  cv::Mat mask = cv::Mat::zeros(image.size(), CV_8UC1);
  cv::fillConvexPoly(mask, floor, 255);
  // Off the walls' feet, whose edges are not the part's.
  cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_RECT, {21, 21}));
  cv::Mat smooth, edges;
  cv::GaussianBlur(image, smooth, {5, 5}, 1.5);
  cv::Canny(smooth, edges, 20, 60);
  edges &= mask;
  // Closes the outline where an edge is weak, so that it encloses the part.
  cv::morphologyEx(edges, edges, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, {9, 9}));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(edges, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  const std::vector<cv::Point>* biggest = nullptr;
  double biggest_area = 100;  // px: smaller outlines are noise
  for (const auto& c : contours) {
    if (const double a = cv::contourArea(c); a > biggest_area) {
      biggest = &c;
      biggest_area = a;
    }
  }
  if (!biggest) return std::nullopt;
  const cv::RotatedRect rect = cv::minAreaRect(*biggest);
  cv::Point2f corners[4];
  rect.points(corners);
  const cv::Point2f side_a = corners[1] - corners[0], side_b = corners[2] - corners[1];
  const cv::Point2f shorter = cv::norm(side_a) < cv::norm(side_b) ? side_a : side_b;
  const cv::Point2f middle = rect.center;
  const cv::Point2f beside = middle + shorter * (10 / std::max(1e-6, cv::norm(shorter)));
  const cv::Matx33d k(rig.left.fx, 0, rig.left.cx, 0, rig.left.fy, rig.left.cy, 0, 0, 1);
  std::vector<cv::Point2d> in{{middle.x, middle.y}, {beside.x, beside.y}}, out;
  cv::undistortPoints(in, out, k,
                      std::vector<double>(rig.left.distortion.begin(), rig.left.distortion.end()));
  const Eigen::Isometry3d camera = base_to_camera.inverse();
  const Eigen::Vector3d up = cell.bin.pose.linear().col(2);
  const Eigen::Vector3d plane = cell.bin.pose.translation() + up * part_height / 2;
  const auto on_plane = [&](const cv::Point2d& p) -> Eigen::Vector3d {
    const Eigen::Vector3d ray = camera.linear() * Eigen::Vector3d(p.x, p.y, 1);
    return camera.translation() + (plane - camera.translation()).dot(up) / ray.dot(up) * ray;
  };
  const Eigen::Vector3d mid = on_plane(out[0]);
  return RoughPart{mid - up * part_height / 2,  // on the floor, below the part's middle
                   (on_plane(out[1]) - mid).normalized()};
}

// Looking down at `point` (straight, or tilted towards `azimuth_deg` in the bin's xy plane)
// with the overview's orientation, the rig's centre `distance` away from it: the point lies
// in the middle of both images. The fine search's view: above the taught face's centre, at
// the part's fine view distance.
Eigen::Isometry3d fine_camera(const cell::CellConfig& cell, const geometry::StereoRig& rig,
                              const Eigen::Vector3d& point, double distance, double tilt_deg = 0,
                              double azimuth_deg = 0) {
  const Eigen::Matrix3d bin = cell.bin.pose.linear();
  const double tilt = tilt_deg * kDeg, az = azimuth_deg * kDeg;
  const Eigen::Vector3d towards =
      bin *
      Eigen::Vector3d(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt));
  // The overview's image y is the bin's -y.
  return left_of_centre(look_at(point, towards, distance, -bin.col(1), 0), rig);
}

// The view, also kept in `folder` as <name>-left.png and -right.png: what a registration
// was made from, for checking it later.
pose::StereoView stereo_view(const msg::StereoFrame& frame, const std::filesystem::path& folder,
                             const std::string& name) {
  pose::StereoView view{grey(frame.left), grey(frame.right), geometry::from_msg(frame.flange_pose)};
  cv::imwrite((folder / (name + "-left.png")).string(), view.left);
  cv::imwrite((folder / (name + "-right.png")).string(), view.right);
  return view;
}

void save_model(const cell::CellData& data, const std::string& part, const pose::TrainedModel& m) {
  vision::save_shape_model(m.model, (data.part_folder(part) / m.registered.file).string());
}

// The camera's exposure for the part, from views of it at the fine view where it is now: down
// while its faces clip, then scaled so that its brightest faces sit below full scale (the
// multiple of the camera's base exposure; the views are kept in no file).
double settle_exposure(CellClient& client, const std::string& part) {
  constexpr int kMaxViews = 10;
  double exposure = kBaseExposure;
  for (int view = 1; view <= kMaxViews; ++view) {
    const auto frame = client.capture(msg::CapturePurpose::registration, exposure);
    const auto check = calib::check_exposure({grey(frame.left), grey(frame.right)});
    const double next = calib::next_exposure(exposure, check);
    std::ostringstream line;
    line << "  exposure " << std::setprecision(3) << exposure << ": "
         << 100 * check.clipped_fraction << " % clipped, bright faces at " << check.bright_grey
         << " grey";
    std::cout << line.str() << std::endl;
    if (next == exposure) {
      if (check.clipped) {
        throw PrepareError(part + ": the part's faces clip even at " + std::to_string(exposure) +
                           " x the camera's base exposure");
      }
      return exposure;
    }
    exposure = next;
  }
  throw PrepareError(part + ": no exposure settled in " + std::to_string(kMaxViews) + " views");
}

// The models of one face of the part as it lies in the reference scene, and its pose.
struct FaceRegistration {
  double exposure = 0;
  pose::FineRegistration fine;  // the first fine model, the part's measured pose
  json fine_files = json::array();
  json overview_files = json::array();
};

// How the reference part lies in one of binpick-sim's reference scenes.
struct Lie {
  std::string scene;                       // binpick-sim --scene
  std::vector<std::string> scene_options;  // binpick-sim's after --scene and --part
  std::string words;                       // " upside down": after the part's name in messages
  std::string prefix;                      // of the captures' files
  sim::Face face;                          // the one that looks up
  Eigen::Isometry3d lying;                 // on the floor (sim::upside_down, sim::tipped_over)
  // Tipped, the part is registered for the overview only: the fine search looks at a leaning
  // part along its face's normal, where the models of the face lying flat fit.
  bool tipped = false;
  // Also an overview model from aside (the overview sees parts all over the bin): each model
  // of a leaning face costs the detector ~13 ms per overview, a flat one ~7.
  bool aside = true;
};

Lie flat_lie(const sim::PartModel& part, sim::Face face) {
  if (face == sim::Face::top) return {"reference", {}, "", "", face, Eigen::Isometry3d::Identity()};
  return {"reference-upside-down", {},   " upside down",
          "upside-down-",          face, sim::upside_down(part.mesh)};
}

// Registers the face of the part that looks up in binpick-sim's reference scene `lie.scene`:
// the part found in the overview, its exposure (or `exposure` when given), its pose measured
// in a fine view, fine models from that view and two tilted ones (paper Fig. 7), and overview
// models (two contrast thresholds, and a view with the part off the image centre: the
// overview sees parts all over the bin, in perspective). The models are saved and appended
// to `registration`; their files are numbered on from those already there.
FaceRegistration register_face(CellClient& client, const cell::CellConfig& cell, const Options& o,
                               const cell::CellData& data, const std::filesystem::path& work_dir,
                               const geometry::StereoRig& rig, const sim::PartModel& part,
                               const Lie& lie, std::optional<double> exposure,
                               cell::PartRegistration& registration) {
  const double fine = registration.fine_distance.value_or(cell.poses.fine_distance);
  const std::string& name = part.part.name;
  const sim::Face face = lie.face;
  const bool top = face == sim::Face::top && !lie.tipped;
  const std::string& prefix = lie.prefix;
  const Eigen::Isometry3d flange_to_left = rig.left_in_flange.inverse();
  const double height = sim::top_height(part.mesh);

  std::vector<std::string> scene_args = {"--scene", lie.scene, "--part", name};
  scene_args.insert(scene_args.end(), lie.scene_options.begin(), lie.scene_options.end());
  std::cout << "registration of " << name << lie.words << ": binpick-sim";
  for (const auto& a : scene_args) std::cout << " " << a;
  std::cout << std::endl;
  const Scene scene(client, o, work_dir / (prefix + lie.scene + "-" + name), scene_args);

  // The overview, through the calibrated hand-eye transform; at the base exposure, which
  // finds the part's outline well enough.
  client.move(cell::overview_camera_pose(cell) * flange_to_left, "the overview pose");
  const auto search = client.capture(msg::CapturePurpose::overview, kBaseExposure);
  const auto captures = data.part_folder(name) / "captures";
  std::filesystem::create_directories(captures);
  const auto found = find_reference_part(grey(search.left), rig,
                                         geometry::from_msg(search.flange_pose), cell, height);
  if (!found) throw PrepareError(name + ": no part found on the bin floor in the overview image");
  const Eigen::Vector3d* rough = &found->position;
  std::cout << "  part found in the overview near x " << std::setprecision(4) << rough->x() * 1e3
            << " y " << rough->y() * 1e3 << " mm" << std::endl;

  // The fine view: the exposure, the part's pose and the first fine model.
  FaceRegistration out;
  pose::RegistrationOptions options;
  options.face = face;
  options.lying = lie.lying;
  const auto file = [&](const char* kind, std::size_t index) {
    return std::string(kind) + "_" + std::to_string(index) + ".yml";
  };
  // The rough position is on the floor; the views look at the taught face's centre.
  const Eigen::Vector3d face_centre = sim::taught_face_centre(part.part, face);
  const Eigen::Vector3d aim =
      *rough + cell.bin.pose.linear().col(2) * (lie.lying * face_centre).z();
  if (!lie.tipped) {
    client.move(fine_camera(cell, rig, aim, fine) * flange_to_left, "the fine view above the part");
    out.exposure = exposure ? *exposure : settle_exposure(client, name);
    const auto fine_view =
        stereo_view(client.capture(msg::CapturePurpose::registration, out.exposure), captures,
                    prefix + "fine-0");
    out.fine = pose::register_fine_view(fine_view, rig, part, cell.bin.pose, *rough,
                                        file("fine", registration.fine_models.size()), options);
  } else {
    // Seen from straight above, a face leaning this far shows its holes' rims half hidden by
    // their bores: the fine view looks along the face's normal (as the sequencer's face view,
    // up to 40 degrees), which leans across the outline's longer side, one way or the other;
    // less tilted where the robot does not reach (x <= 1 m in the reference cell).
    out.exposure = exposure.value_or(kBaseExposure);
    const Eigen::Vector3d across = cell.bin.pose.linear().transpose() * found->across;
    const double lean_deg = sim::lean_from_flat(lie.lying) / kDeg;
    out.fine.reason = "no fine view along its face reached";
    int views = 0;
    for (const double sign : {1.0, -1.0}) {
      const double azimuth_deg = std::atan2(sign * across.y(), sign * across.x()) / kDeg;
      for (const double tilt_deg : {std::min(lean_deg, 40.0), std::min(lean_deg, 40.0) / 2}) {
        try {
          client.move(fine_camera(cell, rig, aim, fine, tilt_deg, azimuth_deg) * flange_to_left,
                      "a fine view along the tipped part's face");
        } catch (const MoveRefused&) {
          continue;
        }
        const auto view =
            stereo_view(client.capture(msg::CapturePurpose::registration, out.exposure), captures,
                        prefix + "fine-" + std::to_string(views++));
        options.lean_azimuth_deg = azimuth_deg;
        out.fine = pose::register_fine_view(view, rig, part, cell.bin.pose, *rough,
                                            file("fine", registration.fine_models.size()), options);
        break;
      }
      if (out.fine.ok) break;
    }
  }
  if (!out.fine.ok) {
    std::string features;
    for (const auto& f : out.fine.features) {
      if (!f.problem.empty()) features += "; " + f.id + ": " + f.problem;
    }
    throw PrepareError(name + ": reference registration" + lie.words +
                       " failed: " + out.fine.reason + features);
  }
  if (!lie.tipped) {
    save_model(data, name, out.fine);
    registration.fine_models.push_back(out.fine.registered);
    out.fine_files.push_back(out.fine.registered.file);
  }
  const Eigen::Isometry3d laid = out.fine.reference_pose;
  const Eigen::Vector3d origin = laid.translation();
  std::cout << "  " << (top ? "reference pose" : "pose") << ": (" << (origin * 1e3).transpose()
            << ") mm, " << out.fine.object.features_used.size() << " features, reprojection "
            << out.fine.object.rms_reprojection_px << " px";
  if (lie.tipped) {
    std::cout << ", leaning " << sim::lean_from_flat(cell.bin.pose.inverse() * laid) / kDeg
              << " deg";
  }
  std::cout << std::endl;

  for (const auto& [tilt, azimuth] : {std::pair{8.0, 0.0}, {8.0, 90.0}}) {
    if (lie.tipped) break;
    const std::string f = file("fine", registration.fine_models.size());
    client.move(fine_camera(cell, rig, laid * face_centre, fine, tilt, azimuth) * flange_to_left,
                "a tilted fine view");
    const auto view =
        stereo_view(client.capture(msg::CapturePurpose::registration, out.exposure), captures,
                    prefix + "fine-" + std::to_string(out.fine_files.size()));
    const auto trained = pose::train_fine_model(view, rig, part, laid, f, options);
    if (!trained.ok) {
      std::cout << "  " << f << " (tilted " << tilt << " deg) not trained: " << trained.reason
                << std::endl;
      continue;
    }
    save_model(data, name, trained);
    registration.fine_models.push_back(trained.registered);
    out.fine_files.push_back(f);
  }

  auto add_overview = [&](const cv::Mat& image, const Eigen::Isometry3d& flange,
                          const pose::RegistrationOptions& overview_options) {
    const std::string f = file("overview", registration.overview_models.size());
    const auto m =
        pose::register_overview_model(image, rig, flange, part, laid, f, overview_options);
    if (!m.ok) throw PrepareError(name + ": overview model " + f + ": " + m.reason);
    save_model(data, name, m);
    registration.overview_models.push_back(m.registered);
    out.overview_files.push_back(f);
    return m;
  };
  client.move(cell::overview_camera_pose(cell) * flange_to_left, "the overview pose");
  const auto overview = client.capture(msg::CapturePurpose::overview, out.exposure);
  const cv::Mat overview_left = grey(overview.left);
  cv::imwrite((captures / (prefix + "overview-left.png")).string(), overview_left);
  const Eigen::Isometry3d overview_flange = geometry::from_msg(overview.flange_pose);
  const auto first = add_overview(overview_left, overview_flange, options);
  // Tipped, no low-contrast model: the one from aside finds more (3 hubs of 100).
  if (!lie.tipped) {
    auto low_contrast = options;
    low_contrast.model.contrast = first.model.contrast * 0.6;
    add_overview(overview_left, overview_flange, low_contrast);
  }
  if (!lie.aside) return out;
  Eigen::Isometry3d aside = cell::overview_camera_pose(cell);
  aside.translation() += cell.bin.pose.linear() * Eigen::Vector3d(0.15, 0.1, 0);
  client.move(aside * flange_to_left, "an overview pose aside");
  const auto aside_frame = client.capture(msg::CapturePurpose::overview, out.exposure);
  const cv::Mat aside_left = grey(aside_frame.left);
  cv::imwrite((captures / (prefix + "overview-aside-left.png")).string(), aside_left);
  add_overview(aside_left, geometry::from_msg(aside_frame.flange_pose), options);
  return out;
}

// Parts lean on their rim against a wall or a neighbour in a pile (a hub, 49 degrees from
// upside down), where the models of the face lying flat do not find them: overview models of
// the part tipped over (sim::tipped_over), its bottom face up, when it leans 20-70 degrees
// that way; and propped steeper, half way from there to standing on its rim (a hub at 70
// degrees, as they lean on a neighbour; sim::propped_on_rim). A part that does not tip, or a
// lean whose registration fails, is reported so; the part keeps its other models.
json register_tipped(CellClient& client, const cell::CellConfig& cell, const Options& o,
                     const cell::CellData& data, const std::filesystem::path& work_dir,
                     const geometry::StereoRig& rig, const sim::PartModel& part, double exposure,
                     cell::PartRegistration& registration) {
  Eigen::Isometry3d lying;
  try {
    lying = sim::tipped_over(part.mesh);
  } catch (const std::invalid_argument& e) {
    return {{{"skipped", e.what()}}};
  }
  const double natural = sim::lean_from_flat(lying);
  if (natural < 20 * kDeg || natural > 70 * kDeg) {
    return {{{"skipped", "tipped over it leans " + std::to_string(natural / kDeg) +
                             " deg, not 20-70: its flat models serve"}}};
  }
  const double steep = (natural + std::numbers::pi / 2) / 2;
  std::ostringstream steep_deg;
  steep_deg << std::fixed << std::setprecision(1) << steep / kDeg;
  const Lie lies[] = {
      {"reference-tipped", {}, " tipped over", "tipped-", sim::Face::bottom, lying, true},
      {"reference-tipped",
       {"--lean-deg", steep_deg.str()},
       " propped at " + steep_deg.str() + " deg",
       "propped-",
       sim::Face::bottom,
       sim::propped_on_rim(part.mesh, std::stod(steep_deg.str()) * kDeg),
       true,
       false}};
  json out = json::array();
  for (const Lie& lie : lies) {
    try {
      const auto tipped =
          register_face(client, cell, o, data, work_dir, rig, part, lie, exposure, registration);
      out.push_back(
          {{"pose", pose_json(tipped.fine.reference_pose)},
           {"lean_deg",
            sim::lean_from_flat(cell.bin.pose.inverse() * tipped.fine.reference_pose) / kDeg},
           {"features_used", tipped.fine.object.features_used},
           {"reprojection_rms_px", tipped.fine.object.rms_reprojection_px},
           {"overview_models", tipped.overview_files}});
    } catch (const PrepareError& e) {
      std::cout << "  not registered" << lie.words << ": " << e.what() << std::endl;
      out.push_back({{"skipped", e.what()}});
    }
  }
  return out;
}

// A flat part stands on its edge in a pile (a connecting rod on a cap bolt boss and its small
// eye, sim::on_edge), where no face shows: overview models of it standing so, from above and
// from aside (the detector's candidates; RegisteredModel::on_edge), its pose measured in a
// fine view above it by pose::fit_edge_stance. Only for a rod: a disc on its rim rolls.
json register_on_edge(CellClient& client, const cell::CellConfig& cell, const Options& o,
                      const cell::CellData& data, const std::filesystem::path& work_dir,
                      const geometry::StereoRig& rig, const sim::PartModel& part, double exposure,
                      cell::PartRegistration& registration) {
  const std::string& name = part.part.name;
  if (!std::holds_alternative<sim::Rod>(part.part.shape)) {
    return {{"skipped", "not a rod: it does not stand on its edge"}};
  }
  std::cout << "registration of " << name << " on its edge: binpick-sim --scene reference-on-edge"
            << std::endl;
  const Scene scene(client, o, work_dir / ("on-edge-reference-" + name),
                    {"--scene", "reference-on-edge", "--part", name});
  const Eigen::Isometry3d flange_to_left = rig.left_in_flange.inverse();
  const pose::EdgeStance stance(part);
  const auto& standing = stance.stances().front();
  client.move(cell::overview_camera_pose(cell) * flange_to_left, "the overview pose");
  const auto search = client.capture(msg::CapturePurpose::overview, kBaseExposure);
  double height = 0;
  for (const auto& t : standing.top) height = std::max(height, t.z());
  const auto found = find_reference_part(grey(search.left), rig,
                                         geometry::from_msg(search.flange_pose), cell, height);
  if (!found) throw PrepareError(name + ": no part found on the bin floor in the overview image");
  const Eigen::Vector3d aim =
      found->position + cell.bin.pose.linear().col(2) * standing.mean_height;
  const double fine = registration.fine_distance.value_or(cell.poses.fine_distance);
  client.move(fine_camera(cell, rig, aim, fine) * flange_to_left, "the fine view above the part");
  const auto captures = data.part_folder(name) / "captures";
  const auto view = stereo_view(client.capture(msg::CapturePurpose::registration, exposure),
                                captures, "on-edge-fine-0");
  const auto fit = pose::fit_edge_stance(view, rig, stance, cell.bin.pose, aim);
  if (!fit.ok) throw PrepareError(name + ": on its edge: " + fit.reason);
  const Eigen::Vector3d at = fit.part_in_base.translation();
  std::cout << "  pose on its edge: (" << (at * 1e3).transpose() << ") mm, outline scores "
            << std::setprecision(3) << fit.score << " left, " << fit.right_score << " right"
            << std::endl;

  json files = json::array();
  auto add_overview = [&](const Eigen::Isometry3d& camera, const char* where,
                          const std::string& capture) {
    client.move(camera * flange_to_left, where);
    const auto frame = client.capture(msg::CapturePurpose::overview, exposure);
    const cv::Mat left = grey(frame.left);
    cv::imwrite((captures / ("on-edge-" + capture + "-left.png")).string(), left);
    const std::string f =
        "overview_" + std::to_string(registration.overview_models.size()) + ".yml";
    auto m = pose::register_overview_model(left, rig, geometry::from_msg(frame.flange_pose), part,
                                           fit.part_in_base, f);
    if (!m.ok) throw PrepareError(name + ": on its edge: overview model " + f + ": " + m.reason);
    save_model(data, name, m);
    m.registered.on_edge = true;
    registration.overview_models.push_back(m.registered);
    files.push_back(f);
  };
  add_overview(cell::overview_camera_pose(cell), "the overview pose", "overview");
  Eigen::Isometry3d aside = cell::overview_camera_pose(cell);
  aside.translation() += cell.bin.pose.linear() * Eigen::Vector3d(0.15, 0.1, 0);
  add_overview(aside, "an overview pose aside", "overview-aside");
  return {{"pose", pose_json(fit.part_in_base)},
          {"scores", {fit.score, fit.right_score}},
          {"overview_models", files}};
}

// The part's registration: its top face lying as taught (the reference pose, the exposure),
// then, when its file declares bottom-face features, the part turned over (models only: a
// part lying upside down in the pile shows that face to the detector and the fine search).
json register_part(CellClient& client, const cell::CellConfig& cell, const Options& o,
                   const cell::CellData& data, const std::filesystem::path& work_dir,
                   const std::string& name) {
  const auto start = Clock::now();
  const auto part =
      sim::make_part_model(sim::load_part(config::default_config_path("parts/" + name + ".yaml")));
  cell::PartRegistration registration;
  registration.part = name;
  const auto rig = pose::load_rig(data);
  try {
    registration.fine_distance = pose::fine_view_distance(part.part, rig, cell.poses.fine_distance);
  } catch (const vision::VisionError& e) {
    throw PrepareError(e.what());
  }
  std::cout << "fine views of " << name << " from " << std::setprecision(4)
            << *registration.fine_distance * 1e3 << " mm: its faces' features whole in both images"
            << std::endl;
  const auto top = register_face(client, cell, o, data, work_dir, rig, part,
                                 flat_lie(part, sim::Face::top), {}, registration);
  registration.reference_pose = top.fine.reference_pose;
  registration.reference_flange = top.fine.reference_flange;
  json report = {{"part", name},
                 {"fine_distance_mm", *registration.fine_distance * 1e3},
                 {"exposure", top.exposure},
                 {"reference_pose", pose_json(top.fine.reference_pose)},
                 {"features_used", top.fine.object.features_used},
                 {"reprojection_rms_px", top.fine.object.rms_reprojection_px},
                 {"overview_models", top.overview_files},
                 {"fine_models", top.fine_files}};
  const bool has_bottom = std::any_of(part.part.features.begin(), part.part.features.end(),
                                      [](const sim::Feature& f) { return f.normal.z() < -0.999; });
  if (has_bottom) {
    const auto bottom =
        register_face(client, cell, o, data, work_dir, rig, part, flat_lie(part, sim::Face::bottom),
                      top.exposure, registration);
    report["upside_down"] = {{"pose", pose_json(bottom.fine.reference_pose)},
                             {"features_used", bottom.fine.object.features_used},
                             {"reprojection_rms_px", bottom.fine.object.rms_reprojection_px},
                             {"overview_models", bottom.overview_files},
                             {"fine_models", bottom.fine_files}};
    report["tipped"] =
        register_tipped(client, cell, o, data, work_dir, rig, part, top.exposure, registration);
  }
  try {
    report["on_edge"] =
        register_on_edge(client, cell, o, data, work_dir, rig, part, top.exposure, registration);
  } catch (const PrepareError& e) {
    std::cout << "  not registered on its edge: " << e.what() << std::endl;
    report["on_edge"] = {{"skipped", e.what()}};
  }

  for (const auto& g : part.part.grasps) {
    registration.grasps.push_back({.id = g.id,
                                   .tool_in_base = registration.reference_pose * g.pose,
                                   .opening = g.opening,
                                   .symmetry_order = g.rotational_symmetry});
  }
  cell::write_registration(data, registration);
  std::cout << "  " << registration.overview_models.size() << " overview and "
            << registration.fine_models.size() << " fine models, " << registration.grasps.size()
            << " taught grasps: wrote " << data.registration_file(name).string() << " ("
            << seconds_since(start) << ")" << std::endl;
  report["grasps"] = registration.grasps.size();
  report["seconds"] = std::chrono::duration<double>(Clock::now() - start).count();
  return report;
}

Options parse(config::ArgReader& args) {
  Options o;
  while (args.next()) {
    if (args.is("--config")) {
      o.cell_file = args.value();
    } else if (args.is("--data")) {
      o.data_dir = args.value();
    } else if (args.is("--parts")) {
      o.parts.clear();
      std::stringstream s(args.value());
      for (std::string item; std::getline(s, item, ',');) {
        if (item.empty()) args.fail("--parts: expected NAME[,NAME...]");
        o.parts.push_back(item);
      }
      if (o.parts.empty()) args.fail("--parts: expected NAME[,NAME...]");
    } else if (args.is("--no-parts")) {
      o.parts.clear();
    } else if (args.is("--domain")) {
      o.domain = static_cast<int>(args.integer(0, 232));
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--board")) {
      const auto& v = args.value();
      const auto x = v.find('x');
      if (x == std::string::npos) args.fail("--board: expected COLSxROWS, got '" + v + "'");
      o.board.inner_cols = static_cast<int>(args.integer(v.substr(0, x), 2, 100));
      o.board.inner_rows = static_cast<int>(args.integer(v.substr(x + 1), 2, 100));
      if (o.board.inner_cols == o.board.inner_rows) {
        args.fail("--board: " + v + ": a board with as many rows as columns has no unique " +
                  "orientation");
      }
    } else if (args.is("--square")) {
      o.board.square_m = args.number(1, 200) * 1e-3;
    } else if (args.is("--stations")) {
      o.stations = static_cast<int>(args.integer(4, kMaxStations));
    } else if (args.is("--no-calibration")) {
      o.calibrate = false;
    } else if (args.is("--time-scale")) {
      o.time_scale = args.number(0.1, 1000);
    } else if (args.is("--seed")) {
      o.seed = static_cast<std::uint64_t>(args.integer(0, std::int64_t{1} << 40));
    } else if (args.is("--log-level")) {
      const auto level = log::parse_level(args.value());
      if (!level) args.fail("--log-level: expected debug, info, warn or error");
      log::set_level(*level);
      o.process_log_level = args.value();
    } else {
      args.unknown();
    }
  }
  return o;
}

}  // namespace

int cell_prepare(config::ArgReader args) {
  const auto start = Clock::now();
  const Options o = parse(args);
  // Everything a user can get wrong is checked before anything starts (exit 2, one line).
  const auto cell = cell::load_cell_config(o.cell_file);
  for (const auto& name : o.parts) {
    sim::load_part(config::default_config_path("parts/" + name + ".yaml"));
  }
  const cell::CellData data(o.data_dir.empty() ? cell.data_folder : o.data_dir);
  std::error_code ec;
  if (std::filesystem::exists(data.root(), ec) && !std::filesystem::is_directory(data.root(), ec)) {
    usage_error("--data: " + data.root().string() + " is not a folder");
  }
  if (!o.json_path.empty()) {
    const auto dir = std::filesystem::path(o.json_path).parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir, ec)) {
      usage_error("--json: " + o.json_path + ": no directory " + dir.string());
    }
  }
  if (!o.calibrate) pose::load_rig(data);  // the calibration that registration will use
  std::filesystem::create_directories(data.root() / "calibration");

  // The gateways' command-id journals: nothing to keep once the run is over.
  auto work_dir =
      std::filesystem::temp_directory_path() / ("binpick-prepare-" + std::to_string(::getpid()));
  struct RemoveAll {
    std::filesystem::path path;
    ~RemoveAll() {
      std::error_code ignored;
      std::filesystem::remove_all(path, ignored);
    }
  } cleanup{work_dir};

  json report = {{"data_folder", data.root().string()}};
  try {
    CellClient client(o.domain, cell.cell_id);
    if (o.calibrate) report["calibration"] = calibrate(client, cell, o, data, work_dir);
    report["parts"] = json::array();
    std::optional<double> exposure;
    for (const auto& name : o.parts) {
      report["parts"].push_back(register_part(client, cell, o, data, work_dir, name));
      const double e = report["parts"].back().at("exposure").get<double>();
      exposure = std::min(exposure.value_or(e), e);
    }
    if (exposure) {
      // One camera for every part: the exposure none of them clips at, parts registered
      // before included.
      const auto before = data.registered_parts();
      const bool others = std::any_of(before.begin(), before.end(), [&](const std::string& p) {
        return std::find(o.parts.begin(), o.parts.end(), p) == o.parts.end();
      });
      if (others) exposure = std::min(*exposure, cell::read_camera_settings(data).exposure);
      cell::write_camera_settings(data, {.exposure = *exposure});
      report["exposure"] = *exposure;
      std::cout << "camera exposure " << *exposure << " x its base: wrote "
                << data.camera_file().string() << std::endl;
    }
  } catch (const PrepareError& e) {
    std::cerr << "binpick: cell prepare: " << e.what() << "\n";
    return 1;
  } catch (const vision::VisionError& e) {
    std::cerr << "binpick: cell prepare: " << e.what() << "\n";
    return 1;
  }
  report["seconds"] = std::chrono::duration<double>(Clock::now() - start).count();
  std::cout << "prepared " << data.root().string() << " in " << seconds_since(start) << std::endl;
  if (!o.json_path.empty()) {
    std::ofstream out(o.json_path);
    out << report.dump(2) << "\n";
    if (!out) throw std::runtime_error(o.json_path + ": cannot write");
  }
  return 0;
}

}  // namespace binpick::cli
