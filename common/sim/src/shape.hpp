// Plane geometry shared by validation (part.cpp) and mesh generation (model.cpp).
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <vector>

#include "binpick/sim/part.hpp"

namespace binpick::sim::shape {

// Thinnest wall between two boundaries of a valid part; anything thinner is a modelling error
// (and would give slivers in the mesh).
inline constexpr double min_wall = 0.5e-3;

// Polygon sides for a circle whose chords stay within `max_chord_error`; a multiple of 4 so
// that the extremes along x and y are vertices.
int circle_segments(double radius, double max_chord_error);
// Radius of the regular polygon of `segments` sides with the circle's area: volumes and
// masses then match the described solid, and edges straddle the true circle evenly.
double polygon_radius(double radius, int segments);
std::vector<Eigen::Vector2d> circle_polygon(const Eigen::Vector2d& centre, double radius,
                                            double max_chord_error);

// Top of step `i` of a stepped disc (bottom at z = 0).
double step_top(const SteppedDisc& disc, std::size_t i);
// The step whose top face the hole circle's holes open into (they pass through every step
// below it too); nullopt if the holes cross a step's edge.
std::optional<std::size_t> hole_step(const SteppedDisc& disc);
Eigen::Vector2d hole_centre(const HoleCircle& circle, int index);

// Pocket of the I-section shank, counter-clockwise; valid only with a pocket depth > 0.
std::array<Eigen::Vector2d, 4> rod_pocket(const Rod& rod);
// The boundary loops of the rod's outline, the union of eyes, shank and bosses, each
// counter-clockwise: one loop for a valid rod; more when a boss is not joined to the rest or
// the union encloses a gap.
std::vector<std::vector<Eigen::Vector2d>> rod_outline_loops(const Rod& rod, double max_chord_error);

// Distance from p to a convex counter-clockwise polygon (0 inside).
double distance_to_convex(const Eigen::Vector2d& p, const std::array<Eigen::Vector2d, 4>& poly);

}  // namespace binpick::sim::shape
