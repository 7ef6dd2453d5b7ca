// Parts of the simulation twin (DESIGN §7), described by data in config/parts/*.yaml:
// millimetres and degrees in files, SI units (metres, radians, kg) in these structs.
//
// Part frame: z along the part's axis (stepped disc) or normal to the rod's plane, z = 0 on
// the bottom face, the origin on the axis (stepped disc) or at the big eye's centre with x
// towards the small eye (rod).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "binpick/config/config.hpp"
#include "binpick/sim/mesh.hpp"

namespace binpick::sim {

// One cylinder of a stepped disc, stacked on the one before.
struct Step {
  double diameter = 0;
  double height = 0;
};

struct HoleCircle {
  double diameter = 0;  // of the circle through the hole centres
  int count = 0;
  double hole_diameter = 0;
  double phase = 0;  // angle of the first hole from +x, counter-clockwise [rad]
};

// A stack of coaxial cylinders, each narrower than the one below, with a central through
// bore and through holes on a circle (wheel hub, brake disc).
struct SteppedDisc {
  double bore_diameter = 0;
  std::vector<Step> steps;  // bottom first
  std::optional<HoleCircle> hole_circle;
};

struct Eye {
  double diameter = 0;
  double bore_diameter = 0;
};

// The shank joins the eyes' centres with a tapered band; its I-section is a pocket of
// `pocket_depth` on the top and on the bottom, leaving flanges of `flange_width` at its sides.
struct Shank {
  double width_at_big_eye = 0;
  double width_at_small_eye = 0;
  double flange_width = 0;
  double pocket_depth = 0;  // 0: a plain rectangular section
};

// A cylindrical boss of the rod's full thickness with a through hole (cap bolts).
struct Boss {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double diameter = 0;
  double hole_diameter = 0;
};

// A flat connecting rod of uniform thickness: big eye at the origin, small eye at
// (length, 0), the shank between them, bosses anywhere they join the outline.
struct Rod {
  double length = 0;  // centre distance of the eyes
  double thickness = 0;
  Eye big_eye;
  Eye small_eye;
  Shank shank;
  std::vector<Boss> bosses;
};

enum class FeatureKind { circle, pattern };

// What the pose estimator finds in the images: a circle (hole edge) or a registered pattern.
struct Feature {
  std::string id;
  FeatureKind kind = FeatureKind::circle;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double radius = 0;  // circles only
};

// A taught grasp: the gripper's tool frame in the part frame (tool z = approach direction).
struct Grasp {
  std::string id;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  double opening = 0;  // gripper opening
  // The grasp repeats every 360°/n about the part's z axis; 1 = no symmetry.
  int rotational_symmetry = 1;
};

// Hints for the renderer; defaults look like machined steel.
struct Look {
  double albedo = 0.55;
  double specular = 0.6;
  double shininess = 40;
};

struct Part {
  std::string name;
  std::string file;
  std::variant<SteppedDisc, Rod> shape;
  // Exactly one is given in the file; the other follows from the mesh's volume.
  std::optional<double> density;  // kg/m³
  std::optional<double> mass;     // kg
  Look look;
  std::vector<Feature> features;
  std::vector<Grasp> grasps;
  double max_chord_error = 0.05e-3;  // of circles approximated by polygons
  // Boxes in the largest ring of the collision model; smaller rings get no more than keep
  // their corners as close to the circle.
  int collision_ring_segments = 16;
};

// Reads and validates a part file; every problem is a ConfigError naming file, line and key.
Part load_part(const std::string& path);
// The same for a document already loaded (`root` is its top-level value).
Part parse_part(const config::Value& root);

// An oriented box of the collision model: its centre's pose and half extents in the part frame.
struct Box {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();
};

struct MassProperties {
  double mass = 0;
  Eigen::Vector3d centre_of_mass = Eigen::Vector3d::Zero();
};

// Everything the twin derives from a part description.
struct PartModel {
  Part part;
  Mesh mesh;
  std::vector<Box> collision_boxes;
  MassProperties mass;
  Eigen::MatrixXd feature_distances;
};

// Of a part as load_part/parse_part accept it (validation guarantees what meshing assumes).
Mesh make_mesh(const Part& part);
// A compound of boxes covering the solid (holes ignored), for Bullet and FCL.
std::vector<Box> make_collision_boxes(const Part& part);
MassProperties mass_properties(const Part& part, const Mesh& mesh);
// Symmetric matrix of the distances between feature positions, in feature order.
Eigen::MatrixXd feature_distances(const std::vector<Feature>& features);
// Largest distance of any feature from the line through any two others; the pose estimator
// needs three features well off one line to build a frame.
double max_feature_offset_from_line(const std::vector<Feature>& features);
// The face of a part that looks up: its top (lying as its file describes it, z up) or its
// bottom (turned over about its x axis).
enum class Face { top, bottom };
// The part's taught face: the plane most of the features of `face` (normal +z for the top,
// -z for the bottom) lie in, centred under the middle of those features (the centre of the
// smallest circle through their centres: a hub's axis, between a rod's eyes). A rigid 2D
// pattern fits one plane only, so the overview and fine models keep this face's edges and a
// match's position is this point's; the fine search looks at it.
Eigen::Vector3d taught_face_centre(const Part& part, Face face = Face::top);
// The radius about taught_face_centre (in the part's xy plane) within which all of the face's
// features lie, their circles whole: what a fine view must see of the part.
double taught_face_radius(const Part& part, Face face = Face::top);
// The outline of a face as a view along its normal sees it: for a stepped disc, the rim of
// its top step (top face) or of its bottom step (bottom face), a circle about the part's axis
// in that step's face; nullopt for a rod. A brake disc's hat rim lies inside its underside's
// outline, on plain face: an edge there shows which face looks up.
struct Rim {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // in the part frame
  double radius = 0;
};
std::optional<Rim> face_rim(const Part& part, Face face);
// Turns the part over about its x axis: the frame in which its bottom face looks up (+z).
Eigen::Isometry3d turned_over_about_x();
// The part turned over onto its top (its highest point on the floor): in the floor's frame (z
// up, the floor at z = 0), its origin above the floor's origin.
Eigen::Isometry3d upside_down(const Mesh& mesh);
// The part turned over onto its top, then tipped about the floor's y over the edge it lies on
// until a second point of its mesh touches the floor: how a part lies on its rim leaning
// against a wall or a neighbour (a wheel hub: on its flange's rim and its hub's end, 49.4
// degrees from upside down, its origin 57 mm up). In the floor's frame (z up, the floor at
// z = 0), its origin above the floor's origin. std::invalid_argument for a mesh that does not
// tip (no point beyond the edge).
Eigen::Isometry3d tipped_over(const Mesh& mesh);
// The part turned over onto its top, then tipped the same way as tipped_over by `lean` [rad]
// (0..pi/2) and lowered onto the floor: how a part leans steeper than that on a neighbour,
// propped there, on the one point of its rim lowest (a hub beyond 49.4 degrees: on its
// flange's rim). In the floor's frame, its origin above the floor's origin.
// std::invalid_argument for a lean outside 0..pi/2.
Eigen::Isometry3d propped_on_rim(const Mesh& mesh, double lean);
// The part stood on its edge: turned a quarter about its x axis (its -y side down), then
// rolled in its own plane until its centre of mass lies above the points it stands on: how a
// flat part stands in a pile (a connecting rod on a cap bolt boss and its small eye, 8.4
// degrees from its axis level). In the floor's frame, its origin above the floor's origin.
// std::invalid_argument for an empty mesh.
Eigen::Isometry3d on_edge(const Mesh& mesh);
// The angle between the part's z and the floor's normal, up or down: how far it leans from
// lying on a face (0 flat or upside down).
double lean_from_flat(const Eigen::Isometry3d& pose_on_floor);
// The part's own frame turned over onto the same solid, when there is one: a rod whose bosses
// mirror about its axis, turned over about x through its mid-plane (a stepped disc has
// none). A pose and that pose times this turn place the same solid: lying upside down, a rod
// is seen and grasped as if it lay upright.
std::optional<Eigen::Isometry3d> turned_over_symmetry(const Part& part);
PartModel make_part_model(Part part);

}  // namespace binpick::sim
