#include "sequencer_node.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>

#include "binpick/calib/calib_io.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/log/log.hpp"

namespace binpick::sequencer {
namespace {

// Frames of this many of our latest captures are kept: the overview and the views of a pick.
constexpr std::size_t kFramesKept = 8;
constexpr std::size_t kControlsRemembered = 64;

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

Geometry geometry_of(const service::Runtime& runtime, const Settings& settings,
                     const cell::CellData& data) {
  Geometry g;
  g.overview_camera = cell::overview_camera_pose(runtime.cell());
  g.camera_in_flange = calib::read_hand_eye_file(data.hand_eye_file().string());
  g.rig_centre_in_camera =
      calib::read_stereo_file(data.stereo_file().string()).right_in_left.translation() / 2;
  g.fine_distance = runtime.cell().poses.fine_distance;
  for (const auto& part : data.registered_parts()) {
    if (const auto d = cell::read_registration(data, part).fine_distance) {
      g.part_fine_distance[part] = *d;
    }
  }
  g.overview_distance = (g.overview_camera.inverse() * runtime.cell().bin.pose.translation()).z();
  g.bin = runtime.cell().bin;
  g.workspace_min = Eigen::Vector3d(settings.workspace_min.data());
  g.workspace_max = Eigen::Vector3d(settings.workspace_max.data());
  return g;
}

std::string journal_path(const service::Runtime& runtime, const cell::CellData& data) {
  std::filesystem::create_directories(data.journal_folder());
  return (data.journal_folder() / (runtime.instance() + ".jsonl")).string();
}

// Writes an image as PNG; false for an empty or malformed one.
bool write_png(const std::filesystem::path& path, const msg::Image& image) {
  int type = CV_8UC1;
  std::uint32_t bytes_per_pixel = 1;
  if (image.encoding == msg::ImageEncoding::mono16) {
    type = CV_16UC1;
    bytes_per_pixel = 2;
  } else if (image.encoding == msg::ImageEncoding::bgr8) {
    type = CV_8UC3;
    bytes_per_pixel = 3;
  }
  if (image.width == 0 || image.height == 0 || image.step < image.width * bytes_per_pixel ||
      image.data.size() < std::size_t{image.step} * image.height) {
    return false;
  }
  const cv::Mat mat(static_cast<int>(image.height), static_cast<int>(image.width), type,
                    const_cast<std::uint8_t*>(image.data.data()), image.step);
  return cv::imwrite(path.string(), mat);
}

void emit_vector(YAML::Emitter& y, const msg::Vector3& v) {
  y << YAML::Flow << YAML::BeginSeq << v.x << v.y << v.z << YAML::EndSeq;
}

void emit_candidate(YAML::Emitter& y, const msg::Candidate& c) {
  y << YAML::BeginMap << YAML::Key << "id" << YAML::Value << c.id << YAML::Key << "part"
    << YAML::Value << c.part << YAML::Key << "model_id" << YAML::Value << c.model_id << YAML::Key
    << "image_px" << YAML::Value << YAML::Flow << YAML::BeginSeq << c.image_px.x << c.image_px.y
    << YAML::EndSeq << YAML::Key << "angle_rad" << YAML::Value << c.angle << YAML::Key << "scale"
    << YAML::Value << c.scale << YAML::Key << "score" << YAML::Value << c.score << YAML::Key
    << "position_m" << YAML::Value;
  emit_vector(y, c.position);
  y << YAML::Key << "face_normal" << YAML::Value;
  emit_vector(y, c.face_normal);
  y << YAML::EndMap;
}

const char* gripper_name(msg::GripperAction g) {
  switch (g) {
    case msg::GripperAction::none:
      return "none";
    case msg::GripperAction::open:
      return "open";
    case msg::GripperAction::close:
      return "close";
  }
  return "?";
}

// One point a line, "x y z" in metres (base frame): what point-cloud tools read as .xyz.
bool write_xyz(const std::filesystem::path& path, const std::vector<msg::Vector3>& points) {
  std::ofstream out(path);
  out << std::setprecision(9);
  for (const auto& p : points) out << p.x << ' ' << p.y << ' ' << p.z << '\n';
  return static_cast<bool>(out);
}

const char* status_name(msg::Status s) {
  switch (s) {
    case msg::Status::ok:
      return "ok";
    case msg::Status::failed:
      return "failed";
    case msg::Status::rejected:
      return "rejected";
    case msg::Status::busy:
      return "busy";
  }
  return "?";
}

}  // namespace

SequencerNode::SequencerNode(service::Runtime& runtime, const Settings& settings,
                             const cell::CellData& data)
    : runtime_(runtime),
      settings_(settings),
      data_(data),
      journal_(journal_path(runtime, data)),
      strategy_(settings, geometry_of(runtime, settings, data), journal_.recovered(),
                static_cast<std::uint64_t>(service::now_ns() / 1000)),
      epoch_ns_(steady_ns()),
      commands_out_(runtime.participant(), bus::topics::robot_command),
      captures_out_(runtime.participant(), bus::topics::capture_request),
      events_out_(runtime.participant(), bus::topics::cycle_event),
      records_out_(runtime.participant(), bus::topics::pick_record),
      states_in_(runtime.participant(), bus::topics::robot_state,
                 {.on_data =
                      [this](const msg::RobotState& s) {
                        if (s.cell_id != runtime_.cell_id()) return;
                        post([s](Strategy& st, Now n) { return st.robot_state(s, n); });
                      }}),
      results_in_(runtime.participant(), bus::topics::robot_command_result,
                  {.on_data =
                       [this](const msg::RobotCommandResult& r) {
                         if (r.header.cell_id != runtime_.cell_id()) return;
                         post([r](Strategy& st, Now n) { return st.command_result(r, n); });
                       }}),
      candidates_in_(runtime.participant(), bus::topics::candidates,
                     {.on_data =
                          [this](const msg::Candidates& c) {
                            if (c.header.cell_id != runtime_.cell_id()) return;
                            post([c](Strategy& st, Now n) { return st.candidates(c, n); });
                          }}),
      poses_in_(runtime.participant(), bus::topics::pose_estimate,
                {.on_data =
                     [this](const msg::PoseEstimate& p) {
                       if (p.header.cell_id != runtime_.cell_id()) return;
                       post([p](Strategy& st, Now n) { return st.pose(p, n); });
                     }}),
      plans_in_(runtime.participant(), bus::topics::grasp_plan,
                {.on_data =
                     [this](const msg::GraspPlan& p) {
                       if (p.header.cell_id != runtime_.cell_id()) return;
                       post([p](Strategy& st, Now n) { return st.plan(p, n); });
                     }}),
      frames_in_(
          runtime.participant(), bus::topics::stereo_frame,
          {.on_data =
               [this](const msg::StereoFrame& f) {
                 if (f.header.cell_id != runtime_.cell_id()) return;
                 const auto id = f.header.request_id;
                 {
                   const std::lock_guard lock(mutex_);
                   if (std::find(captures_sent_.begin(), captures_sent_.end(), id) ==
                       captures_sent_.end()) {
                     return;  // another requester's
                   }
                   frames_[id] = f;
                 }
                 post([id, status = f.status, stamp = f.header.stamp_ns](Strategy& st, Now n) {
                   return st.frame_seen(id, status, stamp, n);
                 });
               }}),
      controls_in_(runtime.participant(), bus::topics::cell_control,
                   {.on_data =
                        [this](const msg::CellControl& c) {
                          if (c.header.cell_id != runtime_.cell_id()) return;
                          {
                            const std::lock_guard lock(mutex_);
                            const auto id = c.header.request_id;
                            if (std::find(controls_seen_.begin(), controls_seen_.end(), id) !=
                                controls_seen_.end()) {
                              return;
                            }
                            controls_seen_.push_back(id);
                            if (controls_seen_.size() > kControlsRemembered)
                              controls_seen_.pop_front();
                          }
                          post([c](Strategy& st, Now n) {
                            return st.control(c.command, c.header.request_id, n);
                          });
                        }}),
      statuses_in_(runtime.participant(), bus::topics::service_status,
                   {.on_data = [this](const msg::ServiceStatus& s) {
                     if (s.cell_id != runtime_.cell_id() || s.instance == runtime_.instance()) {
                       return;
                     }
                     if (s.state != msg::ServiceState::ready) return;
                     {
                       const std::lock_guard lock(mutex_);
                       auto& last = peer_ready_stamps_[s.instance];
                       if (last == s.header.stamp_ns) return;
                       last = s.header.stamp_ns;
                     }
                     post([i = s.instance](Strategy& st, Now n) { return st.peer_ready(i, n); });
                   }}) {
  if (const auto& last = journal_.recovered().last_closed) {
    // The crash may have come between the journal and the bus: the same record again (keyed
    // by pick_id, so a reader keeps one).
    auto record = *last;
    record.cell_id = runtime_.cell_id();
    record.header = runtime_.header();
    records_out_.write(record);
  }
  const auto& r = journal_.recovered();
  LOG_INFO << "journal " << journal_.path() << ": last pick " << r.last_pick_id
           << (r.open ? ", pick " + std::to_string(r.open->pick_id) + " open at " + r.open->state
                      : std::string());
  post([](Strategy& st, Now n) { return st.startup(n); });
  runtime_.set_status(msg::ServiceState::ready, strategy_.status());
  worker_ = std::jthread([this](std::stop_token stop) { loop(stop); });
}

SequencerNode::~SequencerNode() {
  worker_.request_stop();
  wake_.notify_all();
  if (worker_.joinable()) worker_.join();
}

Now SequencerNode::now() const {
  return {static_cast<double>(steady_ns() - epoch_ns_) * 1e-9, service::now_ns()};
}

void SequencerNode::post(Step step) {
  {
    const std::lock_guard lock(mutex_);
    inbox_.push_back(std::move(step));
  }
  wake_.notify_one();
}

void SequencerNode::loop(const std::stop_token& stop) {
  while (!stop.stop_requested()) {
    std::deque<Step> steps;
    {
      std::unique_lock lock(mutex_);
      // Deadlines are checked at this period; a reply wakes the loop at once.
      wake_.wait_for(lock, std::chrono::milliseconds(20),
                     [&] { return stop.stop_requested() || !inbox_.empty(); });
      steps.swap(inbox_);
    }
    for (auto& step : steps) apply(step(strategy_, now()));
    apply(strategy_.tick(now()));
    flush();
  }
}

void SequencerNode::apply(Output out) {
  try {
    journal_.append(out.journal, out.run);
  } catch (const std::runtime_error& e) {
    // Without a durable journal a restart could pick a part twice: nothing goes out.
    LOG_ERROR << "pick journal: " << e.what() << "; holding every request";
    runtime_.set_status(msg::ServiceState::degraded, std::string("journal: ") + e.what());
    return;
  }
  for (auto& record : out.records) {
    record.cell_id = runtime_.cell_id();
    record.header = runtime_.header();
    BINPICK_LOG(info, 0) << "pick " << record.pick_id << " " << status_name(record.status)
                         << (record.reason.empty() ? "" : ": " + record.reason) << " (part "
                         << record.part << ", grasp " << record.grasp_id << ", " << record.attempts
                         << " views)";
    records_out_.write(record);
  }
  for (const auto& failure : out.failures) save(failure);
  for (const auto& e : out.events) {
    msg::CycleEvent c;
    c.header = runtime_.header(e.request_id);
    c.pick_id = e.pick_id;
    c.event = e.event;
    c.detail = e.detail;
    BINPICK_LOG(info, e.request_id) << (e.pick_id ? "pick " + std::to_string(e.pick_id) + " " : "")
                                    << e.event << (e.detail.empty() ? "" : ": " + e.detail);
    events_out_.write(c);
  }
  for (auto& capture : out.captures) {
    {
      const std::lock_guard lock(mutex_);
      const auto id = capture.header.request_id;
      if (std::find(captures_sent_.begin(), captures_sent_.end(), id) == captures_sent_.end()) {
        captures_sent_.push_back(id);
        if (captures_sent_.size() > kFramesKept) {
          frames_.erase(captures_sent_.front());
          captures_sent_.pop_front();
        }
      }
    }
    capture.header = runtime_.header(capture.header.request_id);
    unsent_capture_ = capture;
  }
  for (auto& command : out.commands) {
    command.header = runtime_.header(command.header.request_id);
    unsent_command_ = command;
  }
  flush();
  runtime_.set_status(
      strategy_.mode() == Mode::fault ? msg::ServiceState::degraded : msg::ServiceState::ready,
      strategy_.status());
}

void SequencerNode::flush() {
  // Requests are volatile: written before the peer's reader matched, one is lost and costs a
  // whole deadline. Held until a reader is there, while the strategy still waits for it (one
  // request is outstanding at a time: a newer one replaces it); a run that ended sends none.
  const auto mode = strategy_.mode();
  if (mode != Mode::running && mode != Mode::paused && mode != Mode::stopping) {
    unsent_capture_.reset();
    unsent_command_.reset();
  }
  if (unsent_capture_ && captures_out_.matched() > 0) {
    captures_out_.write(*unsent_capture_);
    unsent_capture_.reset();
  }
  if (unsent_command_ && commands_out_.matched() > 0) {
    commands_out_.write(*unsent_command_);
    unsent_command_.reset();
  }
}

void SequencerNode::save(const FailedAttempt& f) {
  namespace fs = std::filesystem;
  const auto folder =
      data_.failures_folder() / (std::to_string(f.pick_id) + "-" + std::to_string(f.attempt));
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) {
    LOG_WARN << "cannot save the failed attempt in " << folder << ": " << ec.message();
    return;
  }
  std::optional<msg::StereoFrame> overview, fine;
  {
    const std::lock_guard lock(mutex_);
    if (const auto it = frames_.find(f.overview_request_id); it != frames_.end())
      overview = it->second;
    if (const auto it = frames_.find(f.capture_request_id); it != frames_.end()) fine = it->second;
  }
  std::vector<std::string> images;
  if (overview && write_png(folder / "overview.png", overview->left))
    images.push_back("overview.png");
  if (fine && write_png(folder / "left.png", fine->left)) images.push_back("left.png");
  if (fine && write_png(folder / "right.png", fine->right)) images.push_back("right.png");
  // What the planner kept the gripper out of: the overview's surface and this view's.
  std::vector<std::string> surfaces;
  if (write_xyz(folder / "overview_surface.xyz", f.overview_surface)) {
    surfaces.push_back("overview_surface.xyz");
  }
  if (f.pose && write_xyz(folder / "surface.xyz", f.pose->surface))
    surfaces.push_back("surface.xyz");

  YAML::Emitter y;
  y << YAML::BeginMap;
  y << YAML::Key << "pick_id" << YAML::Value << f.pick_id;
  y << YAML::Key << "attempt" << YAML::Value << f.attempt;
  y << YAML::Key << "reason" << YAML::Value << f.reason;
  y << YAML::Key << "overview_request_id" << YAML::Value << f.overview_request_id;
  y << YAML::Key << "capture_request_id" << YAML::Value << f.capture_request_id;
  y << YAML::Key << "images" << YAML::Value << YAML::Flow << images;
  y << YAML::Key << "surfaces" << YAML::Value << YAML::Flow << surfaces;
  if (fine) {
    y << YAML::Key << "fine_flange_position_m" << YAML::Value;
    emit_vector(y, fine->flange_pose.position);
  }
  y << YAML::Key << "candidate" << YAML::Value;
  emit_candidate(y, f.candidate);
  y << YAML::Key << "candidates" << YAML::Value << YAML::BeginSeq;
  for (const auto& c : f.candidates) emit_candidate(y, c);
  y << YAML::EndSeq;
  if (f.pose) {
    const auto& p = *f.pose;
    y << YAML::Key << "pose_estimate" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "status" << YAML::Value << status_name(p.status);
    y << YAML::Key << "reason" << YAML::Value << p.reason;
    y << YAML::Key << "part" << YAML::Value << p.part;
    y << YAML::Key << "position_m" << YAML::Value;
    emit_vector(y, p.pose.position);
    y << YAML::Key << "orientation_xyzw" << YAML::Value << YAML::Flow << YAML::BeginSeq
      << p.pose.orientation.x << p.pose.orientation.y << p.pose.orientation.z
      << p.pose.orientation.w << YAML::EndSeq;
    y << YAML::Key << "features" << YAML::Value << p.features.size();
    y << YAML::Key << "distance_residual_m" << YAML::Value << p.distance_residual;
    y << YAML::EndMap;
  }
  if (f.plan) {
    y << YAML::Key << "grasp_plan" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "status" << YAML::Value << status_name(f.plan->status);
    y << YAML::Key << "reason" << YAML::Value << f.plan->reason;
    y << YAML::Key << "grasp_id" << YAML::Value << f.plan->grasp_id;
    y << YAML::Key << "waypoints" << YAML::Value << YAML::BeginSeq;
    for (const auto& w : f.plan->waypoints) {
      y << YAML::Flow << YAML::BeginMap << YAML::Key << "kind" << YAML::Value
        << waypoint_kind_name(w.kind) << YAML::Key << "flange_position_m" << YAML::Value;
      emit_vector(y, w.flange_pose.position);
      y << YAML::Key << "flange_orientation_xyzw" << YAML::Value << YAML::Flow << YAML::BeginSeq
        << w.flange_pose.orientation.x << w.flange_pose.orientation.y << w.flange_pose.orientation.z
        << w.flange_pose.orientation.w << YAML::EndSeq << YAML::Key << "gripper" << YAML::Value
        << gripper_name(w.gripper) << YAML::Key << "opening_m" << YAML::Value << w.gripper_opening
        << YAML::EndMap;
    }
    y << YAML::EndSeq;
    y << YAML::EndMap;
  }
  y << YAML::EndMap;
  std::ofstream(folder / "result.yaml") << y.c_str() << "\n";
  LOG_INFO << "failed attempt saved in " << folder.string();
}

}  // namespace binpick::sequencer
