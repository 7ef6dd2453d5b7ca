#include "journal.hpp"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "binpick/process/durable_file.hpp"

namespace binpick::sequencer {
namespace {

using nlohmann::json;

json pose_json(const msg::Pose& p) {
  return {p.position.x,    p.position.y,    p.position.z,   p.orientation.x,
          p.orientation.y, p.orientation.z, p.orientation.w};
}

msg::Pose pose_from(const json& j) {
  msg::Pose p;
  p.position = {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
  p.orientation = {j.at(3).get<double>(), j.at(4).get<double>(), j.at(5).get<double>(),
                   j.at(6).get<double>()};
  return p;
}

json record_json(const msg::PickRecord& r) {
  const auto& o = r.offset;
  return {{"part", r.part},
          {"status", static_cast<std::uint32_t>(r.status)},
          {"reason", r.reason},
          {"grasp_id", r.grasp_id},
          {"attempts", r.attempts},
          {"pick_pose", pose_json(r.pick_pose)},
          {"offset", {o.tx, o.ty, o.tz, o.rx, o.ry, o.rz}},
          {"started_ns", r.started_ns},
          {"finished_ns", r.finished_ns},
          {"grasp", r.grasp},
          {"candidate_id", r.candidate_id},
          {"candidate_score", r.candidate_score},
          {"detect_ms", r.detect_ms},
          {"pose_ms", r.pose_ms},
          {"grasp_ms", r.grasp_ms}};
}

msg::PickRecord record_from(const json& j, std::uint64_t pick_id) {
  msg::PickRecord r;
  r.pick_id = pick_id;
  r.part = j.at("part").get<std::string>();
  r.status = static_cast<msg::Status>(j.at("status").get<std::uint32_t>());
  r.reason = j.at("reason").get<std::string>();
  r.grasp_id = j.at("grasp_id").get<std::uint32_t>();
  r.attempts = j.at("attempts").get<std::uint32_t>();
  r.pick_pose = pose_from(j.at("pick_pose"));
  const auto& o = j.at("offset");
  r.offset = {o.at(0).get<double>(), o.at(1).get<double>(), o.at(2).get<double>(),
              o.at(3).get<double>(), o.at(4).get<double>(), o.at(5).get<double>()};
  r.started_ns = j.at("started_ns").get<std::int64_t>();
  r.finished_ns = j.at("finished_ns").get<std::int64_t>();
  r.grasp = j.at("grasp").get<std::string>();
  r.candidate_id = j.at("candidate_id").get<std::uint32_t>();
  r.candidate_score = j.at("candidate_score").get<double>();
  r.detect_ms = j.at("detect_ms").get<double>();
  r.pose_ms = j.at("pose_ms").get<double>();
  r.grasp_ms = j.at("grasp_ms").get<double>();
  return r;
}

json segment_json(const Segment& s) {
  json waypoints = json::array();
  for (const auto& w : s.waypoints) {
    waypoints.push_back({{"kind", static_cast<std::uint32_t>(w.kind)},
                         {"pose", pose_json(w.flange_pose)},
                         {"gripper", static_cast<std::uint32_t>(w.gripper)},
                         {"opening", w.gripper_opening},
                         {"speed", w.speed}});
  }
  return {{"phase", s.phase}, {"waypoints", waypoints}};
}

Segment segment_from(const json& j) {
  Segment s;
  s.phase = j.at("phase").get<std::string>();
  for (const auto& w : j.at("waypoints")) {
    msg::Waypoint p;
    p.kind = static_cast<msg::WaypointKind>(w.at("kind").get<std::uint32_t>());
    p.flange_pose = pose_from(w.at("pose"));
    p.gripper = static_cast<msg::GripperAction>(w.at("gripper").get<std::uint32_t>());
    p.gripper_opening = w.at("opening").get<double>();
    p.speed = w.at("speed").get<double>();
    s.waypoints.push_back(p);
  }
  return s;
}

// One journal line read by `read`; nullopt when it is no JSON or lacks what `read` needs.
template <class Entry, class Read>
std::optional<Entry> parse_line(const std::string& line, const Read& read) {
  try {
    return read(json::parse(line));
  } catch (const json::exception&) {
    return std::nullopt;
  }
}

}  // namespace

std::string to_line(const PickEntry& e) {
  json segments = json::array();
  for (const auto& s : e.segments) segments.push_back(segment_json(s));
  return json{{"pick", e.pick_id},
              {"state", e.state},
              {"request", e.request_id},
              {"attempt", e.attempt},
              {"record", record_json(e.record)},
              {"segments", segments},
              {"segment", e.segment}}
      .dump();
}

std::optional<PickEntry> from_line(const std::string& line) {
  return parse_line<PickEntry>(line, [](const json& j) {
    PickEntry e;
    e.pick_id = j.at("pick").get<std::uint64_t>();
    e.state = j.at("state").get<std::string>();
    e.request_id = j.at("request").get<std::uint64_t>();
    e.attempt = j.at("attempt").get<std::uint32_t>();
    e.record = record_from(j.at("record"), e.pick_id);
    for (const auto& s : j.at("segments")) e.segments.push_back(segment_from(s));
    e.segment = j.at("segment").get<std::size_t>();
    return e;
  });
}

std::string to_line(const RunEntry& e) {
  return json{{"run", e.run_id}, {"mode", e.mode}, {"picked", e.picked}}.dump();
}

std::optional<RunEntry> run_from_line(const std::string& line) {
  return parse_line<RunEntry>(line, [](const json& j) {
    RunEntry e;
    e.run_id = j.at("run").get<std::uint64_t>();
    e.mode = j.at("mode").get<std::string>();
    e.picked = j.at("picked").get<int>();
    return e;
  });
}

PickJournal::PickJournal(std::string path) : path_(std::move(path)) {
  if (path_.empty()) return;
  std::ifstream in(path_);
  std::string text;
  auto& r = recovered_;
  while (std::getline(in, text)) {
    // A line without its newline was cut short by a crash: not a record.
    if (in.eof()) break;
    const auto ids = json::parse(text, nullptr, false);
    if (ids.is_object() && ids.contains("ids")) {
      r.last_pick_id = std::max(r.last_pick_id, ids["ids"].value("pick", std::uint64_t{0}));
      r.last_request_id =
          std::max(r.last_request_id, ids["ids"].value("request", std::uint64_t{0}));
      continue;
    }
    if (auto run = run_from_line(text)) {
      r.run = std::move(run);
      continue;
    }
    const auto e = from_line(text);
    if (!e) continue;
    r.last_pick_id = std::max(r.last_pick_id, e->pick_id);
    r.last_request_id = std::max(r.last_request_id, e->request_id);
    if (e->state == "closed") {
      r.last_closed = e->record;
      if (r.open && r.open->pick_id == e->pick_id) r.open.reset();
    } else {
      r.open = *e;
    }
  }
  in.close();
  // Compacted: the ids, the run, the last closed pick, the open pick.
  std::string compact =
      json{{"ids", {{"pick", r.last_pick_id}, {"request", r.last_request_id}}}}.dump() + "\n";
  if (r.run) compact += to_line(*r.run) + "\n";
  if (r.last_closed) {
    PickEntry closed;
    closed.pick_id = r.last_closed->pick_id;
    closed.state = "closed";
    closed.record = *r.last_closed;
    compact += to_line(closed) + "\n";
  }
  if (r.open) compact += to_line(*r.open) + "\n";
  process::replace_durably(path_, compact);
}

void PickJournal::append(const std::vector<PickEntry>& entries,
                         const std::optional<RunEntry>& run) {
  if (path_.empty() || (entries.empty() && !run)) return;
  std::string lines;
  for (const auto& e : entries) lines += to_line(e) + "\n";
  // A closed pick and the run's count after it in one write: a crash keeps both or neither.
  if (run) lines += to_line(*run) + "\n";
  process::append_durably(path_, lines);
}

}  // namespace binpick::sequencer
