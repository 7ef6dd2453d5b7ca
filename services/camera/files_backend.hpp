// Recorded stereo pairs replayed from a folder, one pair per capture, in name order, from the
// start again after the last: <name>left<rest> with its <name>right<rest> (e.g. 000_left.png
// and 000_right.png, or left.png and right.png), any format OpenCV reads, as grey images.
#pragma once

#include <string>
#include <vector>

#include "backend.hpp"

namespace binpick::camera {

struct StereoFiles {
  std::string left;
  std::string right;
};

// The pairs of `folder`, sorted; throws std::invalid_argument when the folder cannot be read,
// holds no pair, or a left image has no right one.
std::vector<StereoFiles> find_stereo_pairs(const std::string& folder);

class FilesBackend : public Backend {
 public:
  explicit FilesBackend(std::vector<StereoFiles> pairs);
  Images capture(const Eigen::Isometry3d& flange, bool stereo, double exposure) override;
  bool live() const override { return false; }

 private:
  std::vector<StereoFiles> pairs_;
  std::size_t next_ = 0;
};

}  // namespace binpick::camera
