#include "pattern_verbs.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "binpick/vision/shape_model.hpp"

namespace binpick::cli {
namespace {

using json = nlohmann::json;

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) out.push_back(item);
  // "a," has an empty last item that getline drops; keep it so it is reported.
  if (!text.empty() && text.back() == ',') out.emplace_back();
  return out;
}

// `count` comma-separated numbers for the current option, described as `form` in errors.
std::vector<double> numbers(const config::ArgReader& args, const std::string& text,
                            std::size_t count, const std::string& form) {
  const auto items = split(text);
  std::vector<double> out;
  for (const auto& item : items) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(v)) break;
    out.push_back(v);
  }
  if (out.size() != count || items.size() != count) {
    args.fail(args.option() + ": expected " + form + ", got '" + text + "'");
  }
  return out;
}

cv::Rect rect_option(const config::ArgReader& args, const std::string& text) {
  const auto items = split(text);
  if (items.size() != 4) args.fail(args.option() + ": expected x,y,w,h, got '" + text + "'");
  constexpr int max = 1 << 20;
  return {static_cast<int>(args.integer(items[0], -max, max)),
          static_cast<int>(args.integer(items[1], -max, max)),
          static_cast<int>(args.integer(items[2], 1, max)),
          static_cast<int>(args.integer(items[3], 1, max))};
}

std::string rect_text(const cv::Rect& r) {
  return std::to_string(r.x) + "," + std::to_string(r.y) + "," + std::to_string(r.width) + "," +
         std::to_string(r.height);
}

// An 8-bit grey image named by `option`; a usage error naming the file when it cannot be had.
cv::Mat read_grey(const std::string& option, const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    config::usage_error("binpick", option + ": " + path + ": no such file");
  }
  cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (image.empty()) {
    config::usage_error("binpick", option + ": " + path + ": not an image OpenCV can read");
  }
  return image;
}

void require_inside(const std::string& option, const cv::Rect& roi, const cv::Mat& image,
                    const std::string& image_path) {
  if ((roi & cv::Rect(0, 0, image.cols, image.rows)) != roi) {
    config::usage_error("binpick", option + ": " + rect_text(roi) + " is not inside the " +
                                       std::to_string(image.cols) + "x" +
                                       std::to_string(image.rows) + " image " + image_path);
  }
}

}  // namespace

int register_pattern(config::ArgReader args) {
  std::string image_path, mask_path, out_path;
  cv::Rect roi;
  vision::ModelOptions options;
  while (args.next()) {
    if (args.is("--image")) {
      image_path = args.value();
    } else if (args.is("--roi")) {
      roi = rect_option(args, args.value());
    } else if (args.is("--mask")) {
      mask_path = args.value();
    } else if (args.is("--out")) {
      out_path = args.value();
    } else if (args.is("--name")) {
      options.name = args.value();
    } else if (args.is("--levels")) {
      options.pyramid_levels = static_cast<int>(args.integer(1, 6));
    } else if (args.is("--contrast")) {
      options.contrast = args.number(1, 1000);
    } else {
      args.unknown();
    }
  }
  if (image_path.empty()) config::usage_error("binpick", "register pattern: --image F is required");
  if (roi.empty()) config::usage_error("binpick", "register pattern: --roi x,y,w,h is required");
  if (out_path.empty()) config::usage_error("binpick", "register pattern: --out MODEL is required");

  const auto out_dir = std::filesystem::path(out_path).parent_path();
  std::error_code ec;
  if (!out_dir.empty() && !std::filesystem::is_directory(out_dir, ec)) {
    config::usage_error("binpick", "--out: " + out_path + ": no directory " + out_dir.string());
  }
  const cv::Mat image = read_grey("--image", image_path);
  require_inside("--roi", roi, image, image_path);
  cv::Mat mask;
  if (!mask_path.empty()) {
    mask = read_grey("--mask", mask_path);
    if (mask.size() != image.size()) {
      config::usage_error("binpick", "--mask: " + mask_path + " is " + std::to_string(mask.cols) +
                                         "x" + std::to_string(mask.rows) + ", the image " +
                                         std::to_string(image.cols) + "x" +
                                         std::to_string(image.rows));
    }
    mask = mask > 0;
  }
  if (options.name.empty()) {
    // "clip.yml.gz" names the model "clip".
    const auto file = std::filesystem::path(out_path).filename().string();
    options.name = file.substr(0, file.find('.'));
  }
  vision::ShapeModel model;
  try {
    model = vision::create_shape_model(image, roi, mask, options);
  } catch (const vision::VisionError& e) {
    // A region without edges is the user's choice of region: a usage error like a bad --roi.
    config::usage_error("binpick", std::string("register pattern: ") + e.what());
  }
  vision::save_shape_model(model, out_path);
  std::size_t points = 0;
  for (const auto& level : model.levels) points += level.points.size();
  std::cout << out_path << ": model '" << model.name << "', " << model.template_size.width << "x"
            << model.template_size.height << " template, " << model.levels.size() << " levels, "
            << model.levels.front().points.size() << " points on the finest (" << points
            << " in all), contrast " << model.contrast << ", angle step " << model.angle_step_deg
            << " deg\n";
  return 0;
}

int match_patterns(config::ArgReader args) {
  std::vector<std::string> model_paths;
  std::string image_path, json_path, draw_path;
  vision::SearchOptions options;
  while (args.next()) {
    if (args.is("--model")) {
      model_paths = split(args.value());
      for (const auto& p : model_paths) {
        if (p.empty()) args.fail("--model: expected MODEL[,MODEL...], got an empty name");
      }
    } else if (args.is("--image")) {
      image_path = args.value();
    } else if (args.is("--min-score")) {
      options.min_score = args.number(0.01, 1);
    } else if (args.is("--angle")) {
      const auto v = numbers(args, args.value(), 2, "start,extent in degrees");
      if (!(v[1] > 0 && v[1] <= 360)) args.fail("--angle: the extent must be in (0, 360]");
      options.angle_start_deg = v[0];
      options.angle_extent_deg = v[1];
    } else if (args.is("--scale")) {
      const auto v = numbers(args, args.value(), 2, "min,max");
      if (!(v[0] > 0 && v[0] <= v[1] && v[1] <= 10)) {
        args.fail("--scale: expected 0 < min <= max <= 10");
      }
      options.scale_min = v[0];
      options.scale_max = v[1];
    } else if (args.is("--polarity")) {
      const auto& v = args.value();
      if (v == "use") {
        options.polarity = vision::Polarity::use;
      } else if (v == "ignore") {
        options.polarity = vision::Polarity::ignore;
      } else {
        args.fail("--polarity: expected use or ignore, got '" + v + "'");
      }
    } else if (args.is("--max-tilt")) {
      options.max_tilt_deg = args.number(0, 60);
    } else if (args.is("--max-overlap")) {
      options.max_overlap = args.number(0, 1);
    } else if (args.is("--num")) {
      options.num_matches = static_cast<int>(args.integer(0, 100000));
    } else if (args.is("--roi")) {
      options.roi = rect_option(args, args.value());
    } else if (args.is("--json")) {
      json_path = args.value();
    } else if (args.is("--draw")) {
      draw_path = args.value();
    } else {
      args.unknown();
    }
  }
  if (model_paths.empty()) config::usage_error("binpick", "match: --model MODEL is required");
  if (image_path.empty()) config::usage_error("binpick", "match: --image F is required");

  std::vector<vision::ShapeModel> models;
  for (const auto& path : model_paths) {
    try {
      models.push_back(vision::load_shape_model(path));
    } catch (const vision::VisionError& e) {
      config::usage_error("binpick", std::string("--model: ") + e.what());
    }
  }
  const cv::Mat image = read_grey("--image", image_path);
  if (!options.roi.empty()) require_inside("--roi", options.roi, image, image_path);

  const auto start = std::chrono::steady_clock::now();
  const auto matches = vision::find_shape_models(image, models, options);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();

  std::cout << "# model x_px y_px angle_deg scale score sigma_x_px sigma_y_px sigma_angle_deg "
               "sigma_scale\n";
  json found = json::array();
  for (const auto& m : matches) {
    const auto& path = model_paths[static_cast<std::size_t>(m.model_id)];
    char line[256];
    std::snprintf(line, sizeof line, " %.3f %.3f %.3f %.4f %.4f %.4f %.4f %.4f %.5f", m.x_px,
                  m.y_px, m.angle_deg, m.scale, m.score, m.sigma_x_px, m.sigma_y_px,
                  m.sigma_angle_deg, m.sigma_scale);
    std::cout << path << line << "\n";
    found.push_back({{"model", path},
                     {"model_id", m.model_id},
                     {"name", models[static_cast<std::size_t>(m.model_id)].name},
                     {"x_px", m.x_px},
                     {"y_px", m.y_px},
                     {"angle_deg", m.angle_deg},
                     {"scale", m.scale},
                     {"score", m.score},
                     {"sigma_x_px", m.sigma_x_px},
                     {"sigma_y_px", m.sigma_y_px},
                     {"sigma_angle_deg", m.sigma_angle_deg},
                     {"sigma_scale", m.sigma_scale}});
  }
  std::cout << matches.size() << " match" << (matches.size() == 1 ? "" : "es") << " in " << ms
            << " ms\n";

  if (!json_path.empty()) {
    std::ofstream out(json_path);
    out << json{{"image", image_path},
                {"models", model_paths},
                {"matches", found},
                {"search_ms", ms}}
               .dump(2)
        << "\n";
    if (!out) throw std::runtime_error("cannot write " + json_path);
  }
  if (!draw_path.empty()) {
    cv::Mat canvas;
    cv::cvtColor(image, canvas, cv::COLOR_GRAY2BGR);
    const cv::Scalar palette[] = {{0, 200, 0}, {0, 140, 255}, {255, 80, 0}, {200, 0, 200}};
    for (std::size_t i = 0; i < matches.size(); ++i) {
      const auto& m = matches[i];
      const auto& colour = palette[static_cast<std::size_t>(m.model_id) % std::size(palette)];
      for (const auto& p :
           vision::model_points_at(models[static_cast<std::size_t>(m.model_id)], m)) {
        // Sub-pixel dots (4 fractional bits), so the drawing shows how well edges are hit.
        cv::circle(canvas, cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)), 16, colour, cv::FILLED,
                   cv::LINE_AA, 4);
      }
      const cv::Point origin(cvRound(m.x_px), cvRound(m.y_px));
      cv::drawMarker(canvas, origin, colour, cv::MARKER_CROSS, 12, 1);
      cv::putText(canvas, std::to_string(i + 1), origin + cv::Point(6, -6),
                  cv::FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv::LINE_AA);
    }
    if (!cv::imwrite(draw_path, canvas)) throw std::runtime_error("cannot write " + draw_path);
  }
  return 0;
}

}  // namespace binpick::cli
