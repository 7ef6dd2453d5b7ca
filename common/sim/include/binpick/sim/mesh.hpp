// Triangle meshes of the simulation twin: closed solids with shared vertices, in metres.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

namespace binpick::sim {

// Triangles are counter-clockwise seen from outside the solid.
struct Mesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
};

struct WatertightCheck {
  bool watertight = false;
  std::string problem;  // empty when watertight
};

// Every edge used exactly twice, in opposite directions (closed and consistently oriented),
// orientation outward (positive volume), no degenerate triangles, no unshared duplicates.
WatertightCheck check_watertight(const Mesh& mesh);

// A closed box: 8 vertices, 12 outward triangles, centred at the origin.
Mesh box_mesh(const Eigen::Vector3d& half_extents);

// Signed volume by the divergence theorem (positive for an outward-oriented closed mesh).
double volume(const Mesh& mesh);
// Centre of mass of the solid of uniform density the closed mesh bounds.
Eigen::Vector3d centre_of_mass(const Mesh& mesh);
// The highest vertex's z (0 for an empty mesh or one wholly below z = 0): a part's height
// above its bottom face.
double top_height(const Mesh& mesh);

// Triangulates the region inside `outline` and outside every loop of `holes` (indices into
// `points`; loops may be of either orientation, holes disjoint and inside the outline).
// Triangles come out counter-clockwise in the plane. Ear clipping with holes bridged into the
// outline, so every outline and hole edge is an edge of the result by construction; then
// edge flips to the constrained Delaunay triangulation, whose triangles are as compact as
// those edges allow (a rasteriser pays for every pixel block a sliver crosses).
std::vector<std::array<int, 3>> triangulate_polygon(const std::vector<Eigen::Vector2d>& points,
                                                    const std::vector<int>& outline,
                                                    const std::vector<std::vector<int>>& holes);

}  // namespace binpick::sim
