#include "files_backend.hpp"

#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

namespace binpick::camera {

std::vector<StereoFiles> find_stereo_pairs(const std::string& folder) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::directory_iterator it(folder, ec);
  if (ec) throw std::invalid_argument("cannot read folder " + folder + ": " + ec.message());
  std::vector<StereoFiles> pairs;
  for (const auto& entry : it) {
    if (!entry.is_regular_file()) continue;
    const auto name = entry.path().filename().string();
    const auto at = name.find("left");
    if (at == std::string::npos) continue;
    auto right = entry.path();
    right.replace_filename(name.substr(0, at) + "right" + name.substr(at + 4));
    if (!fs::is_regular_file(right)) {
      throw std::invalid_argument(entry.path().string() + " has no " + right.filename().string());
    }
    pairs.push_back({entry.path().string(), right.string()});
  }
  if (pairs.empty()) throw std::invalid_argument("no *left* / *right* image pairs in " + folder);
  std::sort(pairs.begin(), pairs.end(),
            [](const StereoFiles& a, const StereoFiles& b) { return a.left < b.left; });
  return pairs;
}

FilesBackend::FilesBackend(std::vector<StereoFiles> pairs) : pairs_(std::move(pairs)) {}

// A recording's exposure is the one it was recorded with.
Images FilesBackend::capture(const Eigen::Isometry3d&, bool stereo, double) {
  const auto& pair = pairs_[next_];
  next_ = (next_ + 1) % pairs_.size();
  Images out;
  out.left = cv::imread(pair.left, cv::IMREAD_GRAYSCALE);
  if (out.left.empty()) throw CaptureError("cannot read " + pair.left);
  if (stereo) {
    out.right = cv::imread(pair.right, cv::IMREAD_GRAYSCALE);
    if (out.right.empty()) throw CaptureError("cannot read " + pair.right);
  }
  return out;
}

}  // namespace binpick::camera
