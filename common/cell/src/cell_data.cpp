#include "binpick/cell/cell_data.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <fstream>
#include <stdexcept>

#include "binpick/calib/calib_io.hpp"

namespace binpick::cell {
namespace {

using config::Map;
using config::Value;

constexpr int registration_version = 1;

void emit_models(YAML::Emitter& out, const char* key, const std::vector<RegisteredModel>& models) {
  out << YAML::Key << key << YAML::Value << YAML::BeginSeq;
  for (const auto& m : models) {
    out << YAML::BeginMap;
    out << YAML::Key << "file" << YAML::Value << m.file;
    out << YAML::Key << "distance_m" << YAML::Value << m.distance;
    out << YAML::Key << "features" << YAML::Value << YAML::BeginSeq;
    for (const auto& f : m.features) {
      out << YAML::Flow << YAML::BeginMap;
      out << YAML::Key << "id" << YAML::Value << f.id;
      out << YAML::Key << "offset_px" << YAML::Value << YAML::Flow << YAML::BeginSeq
          << f.offset_px.x() << f.offset_px.y() << YAML::EndSeq;
      out << YAML::Key << "radius_px" << YAML::Value << f.radius_px;
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
    if (m.part_in_camera) calib::emit_pose(out, "part_in_camera", *m.part_in_camera);
    if (m.on_edge) out << YAML::Key << "on_edge" << YAML::Value << true;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
}

std::vector<RegisteredModel> parse_models(const Value& list, const std::filesystem::path& folder) {
  std::vector<RegisteredModel> models;
  for (const auto& item : list.as_list()) {
    const Map m = item.as_map({"file", "distance_m", "features", "part_in_camera", "on_edge"});
    RegisteredModel model;
    const Value file = m.required("file");
    model.file = file.as_string();
    if (model.file.empty()) file.fail("expected a model file name");
    if (!std::filesystem::is_regular_file(folder / model.file)) {
      file.fail("the model file " + (folder / model.file).string() + " does not exist");
    }
    model.distance = m.required("distance_m").as_double(1e-3, 100);
    if (const auto features = m.optional("features")) {
      for (const auto& fv : features->as_list()) {
        const Map fm = fv.as_map({"id", "offset_px", "radius_px"});
        FeatureInModel f;
        f.id = fm.required("id").as_string();
        const auto o = fm.required("offset_px").as_numbers(2, -1e5, 1e5);
        f.offset_px = {o[0], o[1]};
        f.radius_px = fm.get("radius_px", 0.0, 0, 1e5);
        model.features.push_back(std::move(f));
      }
    }
    if (const auto pose = m.optional("part_in_camera"))
      model.part_in_camera = calib::parse_pose(*pose);
    model.on_edge = m.get("on_edge", false);
    models.push_back(std::move(model));
  }
  return models;
}

}  // namespace

std::vector<std::string> CellData::registered_parts() const {
  std::vector<std::string> parts;
  const auto folder = root_ / "parts";
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec)) return parts;
  for (const auto& entry : std::filesystem::directory_iterator(folder, ec)) {
    if (std::filesystem::is_regular_file(entry.path() / "registration.yaml")) {
      parts.push_back(entry.path().filename().string());
    }
  }
  std::sort(parts.begin(), parts.end());
  return parts;
}

void write_registration(const CellData& data, const PartRegistration& registration) {
  if (registration.part.empty()) {
    throw std::invalid_argument("write_registration: the registration names no part");
  }
  const auto path = data.registration_file(registration.part);
  std::filesystem::create_directories(path.parent_path());
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "version" << YAML::Value << registration_version;
  out << YAML::Key << "part" << YAML::Value << registration.part;
  emit_models(out, "overview_models", registration.overview_models);
  emit_models(out, "fine_models", registration.fine_models);
  calib::emit_pose(out, "reference_pose", registration.reference_pose);
  calib::emit_pose(out, "reference_flange", registration.reference_flange);
  if (registration.fine_distance) {
    out << YAML::Key << "fine_distance_m" << YAML::Value << *registration.fine_distance;
  }
  out << YAML::Key << "grasps" << YAML::Value << YAML::BeginSeq;
  for (const auto& g : registration.grasps) {
    out << YAML::BeginMap;
    out << YAML::Key << "id" << YAML::Value << g.id;
    calib::emit_pose(out, "tool_in_base", g.tool_in_base);
    out << YAML::Key << "opening_m" << YAML::Value << g.opening;
    out << YAML::Key << "symmetry_order" << YAML::Value << g.symmetry_order;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  // Written whole, then renamed: a reader never sees half a registration.
  const auto partial = path.string() + ".partial";
  {
    std::ofstream file(partial);
    file << "# binpick part registration (binpick cell prepare): models of the reference part,\n"
            "# its measured pose and the taught grasps. Poses map child to parent coordinates.\n"
         << out.c_str() << "\n";
    if (!file) throw std::runtime_error(partial + ": cannot write the registration");
  }
  std::filesystem::rename(partial, path);
}

PartRegistration read_registration(const CellData& data, const std::string& part) {
  const auto path = data.registration_file(part);
  if (!std::filesystem::is_regular_file(path)) {
    throw config::ConfigError(
        path.string(), 0, "",
        "no registration of part '" + part + "' (run binpick cell prepare for this cell and part)");
  }
  const Map m = config::load_file(path.string())
                    .as_map({"version", "part", "overview_models", "fine_models", "reference_pose",
                             "reference_flange", "fine_distance_m", "grasps"});
  const Value version = m.required("version");
  if (version.as_int() != registration_version) {
    version.fail("expected version " + std::to_string(registration_version) + ", got " +
                 version.as_string());
  }
  PartRegistration r;
  const Value name = m.required("part");
  r.part = name.as_string();
  if (r.part != part) name.fail("registers part '" + r.part + "', expected '" + part + "'");
  const auto folder = data.part_folder(part);
  r.overview_models = parse_models(m.required("overview_models"), folder);
  r.fine_models = parse_models(m.required("fine_models"), folder);
  r.reference_pose = calib::parse_pose(m.required("reference_pose"));
  r.reference_flange = calib::parse_pose(m.required("reference_flange"));
  if (m.optional("fine_distance_m")) r.fine_distance = m.get("fine_distance_m", 0.5, 0.05, 5.0);
  for (const auto& gv : m.required("grasps").as_list()) {
    const Map gm = gv.as_map({"id", "tool_in_base", "opening_m", "symmetry_order"});
    TaughtGrasp g;
    g.id = gm.required("id").as_string();
    g.tool_in_base = calib::parse_pose(gm.required("tool_in_base"));
    g.opening = gm.required("opening_m").as_double(0, 1);
    g.symmetry_order = static_cast<int>(gm.get("symmetry_order", std::int64_t{1}, 1, 360));
    r.grasps.push_back(std::move(g));
  }
  return r;
}

void write_camera_settings(const CellData& data, const CameraSettings& settings) {
  if (!(settings.exposure > 0)) {
    throw std::invalid_argument("write_camera_settings: exposure must be > 0");
  }
  const auto path = data.camera_file();
  std::filesystem::create_directories(path.parent_path());
  const auto partial = path.string() + ".partial";
  {
    std::ofstream file(partial);
    file << "# binpick camera settings (binpick cell prepare): the exposure, a multiple of the\n"
            "# camera's base, at which no registered part's brightest face clips.\n"
         << "exposure: " << settings.exposure << "\n";
    if (!file) throw std::runtime_error(partial + ": cannot write the camera settings");
  }
  std::filesystem::rename(partial, path);
}

CameraSettings read_camera_settings(const CellData& data) {
  CameraSettings s;
  const auto path = data.camera_file();
  if (!std::filesystem::exists(path)) return s;
  const Map m = config::load_file(path.string()).as_map({"exposure"});
  s.exposure = m.get("exposure", s.exposure, 1e-3, 100);
  return s;
}

}  // namespace binpick::cell
