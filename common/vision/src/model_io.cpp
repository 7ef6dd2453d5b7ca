// Model files: OpenCV FileStorage (the extension picks YAML, gzipped YAML or JSON). Points
// and directions are flat x,y sequences rather than opencv-matrix nodes so that a JSON file
// stays readable by any tool and a damaged entry can be named precisely on load.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core/persistence.hpp>
#include <string>
#include <vector>

#include "binpick/vision/shape_model.hpp"

namespace binpick::vision {
namespace {

// Written first, so a file of another kind is recognised before its fields are read.
constexpr const char* format_name = "binpick-shape-model";

// Directions are normalised at training in float; this leaves room for that rounding and
// for the text round trip, while a hand-edited or damaged direction is still caught.
constexpr double unit_tolerance = 1e-4;

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw VisionError(path + ": " + problem);
}

std::string level_name(std::size_t l) { return "levels[" + std::to_string(l) + "]"; }

// One check for both directions of the trip: save refuses what load would refuse.
void validate(const ShapeModel& model, const std::string& path) {
  if (model.template_size.width <= 0 || model.template_size.height <= 0) {
    fail(path, "template_size must be positive, got " + std::to_string(model.template_size.width) +
                   "x" + std::to_string(model.template_size.height));
  }
  if (!std::isfinite(model.origin.x) || !std::isfinite(model.origin.y)) {
    fail(path, "origin is not finite");
  }
  if (!std::isfinite(model.contrast) || model.contrast < 0) {
    fail(path, "contrast must be finite and >= 0, got " + std::to_string(model.contrast));
  }
  if (!std::isfinite(model.min_contrast) || model.min_contrast < 0) {
    fail(path, "min_contrast must be finite and >= 0, got " + std::to_string(model.min_contrast));
  }
  if (!std::isfinite(model.angle_step_deg) || model.angle_step_deg <= 0) {
    fail(path,
         "angle_step_deg must be finite and > 0, got " + std::to_string(model.angle_step_deg));
  }
  if (model.levels.empty()) fail(path, "the model has no levels");
  for (std::size_t l = 0; l < model.levels.size(); ++l) {
    const auto& level = model.levels[l];
    const auto name = level_name(l);
    if (level.points.empty()) fail(path, name + ": no points");
    if (level.points.size() != level.directions.size()) {
      fail(path, name + ": " + std::to_string(level.points.size()) + " points but " +
                     std::to_string(level.directions.size()) + " directions");
    }
    if (!std::isfinite(level.radius_px) || level.radius_px < 0) {
      fail(path,
           name + ": radius_px must be finite and >= 0, got " + std::to_string(level.radius_px));
    }
    double max_norm = 0;
    for (std::size_t i = 0; i < level.points.size(); ++i) {
      const auto& p = level.points[i];
      const auto& d = level.directions[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
        fail(path, name + ": point " + std::to_string(i) + " is not finite");
      }
      if (!std::isfinite(d.x) || !std::isfinite(d.y)) {
        fail(path, name + ": direction " + std::to_string(i) + " is not finite");
      }
      const double norm = std::hypot(d.x, d.y);
      if (std::abs(norm - 1) > unit_tolerance) {
        fail(path, name + ": direction " + std::to_string(i) + " is not a unit vector (length " +
                       std::to_string(norm) + ")");
      }
      max_norm = std::max(max_norm, std::hypot(double{p.x}, double{p.y}));
    }
    // The search bounds a model's footprint by its radius; a smaller one would cut it short.
    if (level.radius_px < max_norm * (1 - unit_tolerance) - 1e-3) {
      fail(path, name + ": radius_px " + std::to_string(level.radius_px) +
                     " is smaller than its farthest point (" + std::to_string(max_norm) + ")");
    }
  }
}

void write_pairs(cv::FileStorage& fs, const char* key, const std::vector<cv::Point2f>& v) {
  std::vector<float> flat;
  flat.reserve(v.size() * 2);
  for (const auto& p : v) {
    flat.push_back(p.x);
    flat.push_back(p.y);
  }
  fs << key << flat;
}

// Reads a model file's nodes, naming the key of anything missing or of the wrong kind.
class Reader {
 public:
  explicit Reader(std::string path) : path_(std::move(path)) {}

  const cv::FileNode& require(const cv::FileNode& node, const std::string& key) const {
    if (node.empty() || node.isNone()) fail(path_, "'" + key + "' is missing");
    return node;
  }

  double number(const cv::FileNode& parent, const std::string& key) const {
    const auto node = parent[key];
    require(node, key);
    if (!node.isReal() && !node.isInt()) fail(path_, "'" + key + "' is not a number");
    const double v = node.real();
    if (!std::isfinite(v)) fail(path_, "'" + key + "' is not finite");
    return v;
  }

  int integer(const cv::FileNode& parent, const std::string& key) const {
    const auto node = parent[key];
    require(node, key);
    if (!node.isInt()) fail(path_, "'" + key + "' is not an integer");
    return static_cast<int>(node);
  }

  std::string text(const cv::FileNode& parent, const std::string& key) const {
    const auto node = parent[key];
    require(node, key);
    if (!node.isString()) fail(path_, "'" + key + "' is not a string");
    return node.string();
  }

  std::vector<double> numbers(const cv::FileNode& parent, const std::string& key,
                              std::size_t expected_count = 0) const {
    const auto node = parent[key];
    require(node, key);
    if (!node.isSeq()) fail(path_, "'" + key + "' is not a sequence");
    std::vector<double> out;
    out.reserve(node.size());
    for (const auto& item : node) {
      if (!item.isReal() && !item.isInt()) {
        fail(path_, "'" + key + "'[" + std::to_string(out.size()) + "] is not a number");
      }
      const double v = item.real();
      if (!std::isfinite(v)) {
        fail(path_, "'" + key + "'[" + std::to_string(out.size()) + "] is not finite");
      }
      out.push_back(v);
    }
    if (expected_count != 0 && out.size() != expected_count) {
      fail(path_, "'" + key + "' has " + std::to_string(out.size()) + " numbers, expected " +
                      std::to_string(expected_count));
    }
    return out;
  }

  std::vector<cv::Point2f> pairs(const cv::FileNode& parent, const std::string& key) const {
    const auto flat = numbers(parent, key);
    if (flat.size() % 2 != 0) {
      fail(path_, "'" + key + "' has " + std::to_string(flat.size()) +
                      " numbers, expected x,y pairs (an even count)");
    }
    std::vector<cv::Point2f> out(flat.size() / 2);
    for (std::size_t i = 0; i < out.size(); ++i) {
      out[i] = {static_cast<float>(flat[2 * i]), static_cast<float>(flat[2 * i + 1])};
    }
    return out;
  }

 private:
  std::string path_;
};

ShapeModel read_model(const cv::FileStorage& fs, const std::string& path) {
  const Reader r(path);
  const auto root = fs.root();
  if (!root.isMap() || root["format"].empty() || !root["format"].isString() ||
      root["format"].string() != format_name) {
    fail(path, std::string("not a shape model file (no 'format: ") + format_name + "')");
  }
  const int version = r.integer(root, "version");
  if (version != shape_model_file_version) {
    fail(path, "model file version " + std::to_string(version) + ", expected version " +
                   std::to_string(shape_model_file_version));
  }
  ShapeModel m;
  m.name = r.text(root, "name");
  const auto size = r.numbers(root, "template_size", 2);
  if (size[0] != std::floor(size[0]) || size[1] != std::floor(size[1])) {
    fail(path, "'template_size' must be whole pixels");
  }
  m.template_size = {static_cast<int>(size[0]), static_cast<int>(size[1])};
  const auto origin = r.numbers(root, "origin", 2);
  m.origin = {static_cast<float>(origin[0]), static_cast<float>(origin[1])};
  m.contrast = static_cast<float>(r.number(root, "contrast"));
  m.min_contrast = static_cast<float>(r.number(root, "min_contrast"));
  m.angle_step_deg = r.number(root, "angle_step_deg");
  const auto levels = r.require(root["levels"], "levels");
  if (!levels.isSeq()) fail(path, "'levels' is not a sequence");
  for (const auto& node : levels) {
    const auto name = level_name(m.levels.size());
    if (!node.isMap()) fail(path, name + " is not a map");
    ModelLevel level;
    level.radius_px = static_cast<float>(r.number(node, "radius_px"));
    level.points = r.pairs(node, "points");
    level.directions = r.pairs(node, "directions");
    m.levels.push_back(std::move(level));
  }
  validate(m, path);
  return m;
}

// OpenCV's parsers report "<file>(<line>): <problem>" where other errors put the function
// name; that is what a user can act on.
std::string parse_problem(const cv::Exception& e, const std::string& path) {
  if (e.code != cv::Error::StsParseError) return e.err;
  const std::string where = e.func;
  const auto close = where.find("): ");
  if (where.rfind(path + "(", 0) == 0 && close != std::string::npos) {
    return "line " + where.substr(path.size() + 1, close - path.size() - 1) + ": " +
           where.substr(close + 3);
  }
  return where;
}

}  // namespace

void save_shape_model(const ShapeModel& model, const std::string& path) {
  validate(model, path);
  // Checked here so that a missing directory is one clear error, not OpenCV's log line too.
  const auto directory = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!directory.empty() && !std::filesystem::is_directory(directory, ec)) {
    fail(path, "cannot be written: no directory " + directory.string());
  }
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::WRITE)) fail(path, "cannot be opened for writing");
    fs << "format" << format_name;
    fs << "version" << shape_model_file_version;
    fs << "name" << model.name;
    fs << "template_size"
       << std::vector<int>{model.template_size.width, model.template_size.height};
    fs << "origin" << std::vector<float>{model.origin.x, model.origin.y};
    fs << "contrast" << model.contrast;
    fs << "min_contrast" << model.min_contrast;
    fs << "angle_step_deg" << model.angle_step_deg;
    fs << "levels"
       << "[";
    for (const auto& level : model.levels) {
      fs << "{";
      fs << "radius_px" << level.radius_px;
      write_pairs(fs, "points", level.points);
      write_pairs(fs, "directions", level.directions);
      fs << "}";
    }
    fs << "]";
    fs.release();
  } catch (const cv::Exception& e) {
    fail(path, "cannot be written: " + e.err);
  }
}

ShapeModel load_shape_model(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail(path, "no such file");
  if (!std::filesystem::is_regular_file(path, ec)) fail(path, "not a regular file");
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) {
      fail(path, "cannot be read as a model file (expected .yml, .yml.gz or .json)");
    }
    return read_model(fs, path);
  } catch (const cv::Exception& e) {
    fail(path, "not a valid model file: " + parse_problem(e, path));
  }
}

}  // namespace binpick::vision
