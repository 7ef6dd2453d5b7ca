# Connecting rod of the reference cell (DESIGN §7). Millimetres and degrees.
#
# rod: a flat part of uniform thickness: the big eye at the origin, the small eye at
#   (length_mm, 0), a tapered shank between their centres with an I-section (pockets of
#   pocket_depth_mm on top and bottom, flange_width_mm left at its sides; pocket_depth_mm 0
#   or absent: a plain section), and bosses of full thickness with through holes, anywhere
#   they join the outline into one piece.
# features: derived with `from: big_eye`, `from: small_eye` (the bores' top edges) or
#   `from: boss` + `index` (its hole's top edge), or given explicitly (see wheel_hub.yaml).
# Part frame: z = 0 on the bottom face, origin at the big eye's centre, x to the small eye.
name: connecting_rod
kind: rod
rod:
  length_mm: 150
  thickness_mm: 20
  big_eye: {diameter_mm: 60, bore_diameter_mm: 40}
  small_eye: {diameter_mm: 30, bore_diameter_mm: 20}
  shank: {width_at_big_eye_mm: 24, width_at_small_eye_mm: 14, flange_width_mm: 3,
          pocket_depth_mm: 5}
  # Cap bolt bosses beside the big eye, off the rod's axis: with the eyes they give the pose
  # estimator non-collinear features.
  bosses:
    - {position_mm: [0, 29], diameter_mm: 16, hole_diameter_mm: 8}
    - {position_mm: [0, -29], diameter_mm: 16, hole_diameter_mm: 8}
density_kg_m3: 7850   # forged steel
look: {albedo: 0.5, specular: 0.65, shininess: 50}
features:
  - {id: big_eye, kind: circle, from: big_eye}
  - {id: small_eye, kind: circle, from: small_eye}
  - {id: bolt_0, kind: circle, from: boss, index: 0}
  - {id: bolt_1, kind: circle, from: boss, index: 1}
grasps:
  # Parallel jaws across the shank, from above: at its middle, or nearer an eye where a
  # neighbour lies beside the middle.
  - {id: shank, position_mm: [75, 0, 10], rpy_deg: [180, 0, 0], opening_mm: 30, symmetry: none}
  - {id: shank_big_end, position_mm: [50, 0, 10], rpy_deg: [180, 0, 0], opening_mm: 34,
     symmetry: none}
  - {id: shank_small_end, position_mm: [105, 0, 10], rpy_deg: [180, 0, 0], opening_mm: 28,
     symmetry: none}
  # Standing on its edge (on a boss and its small eye, its plane upright: sim::on_edge), the
  # rod is gripped across its thickness at the shank's middle from above: tool z = -y (down,
  # towards the edge it stands on), tool y = z (the jaws close across the thickness).
  - {id: shank_on_edge, position_mm: [75, 0, 10], rpy_deg: [90, 0, 0], opening_mm: 30,
     symmetry: none}
  # Jaws opening inside the big eye's bore: nothing beside the rod is in their way.
  - {id: big_eye_inside, position_mm: [0, 0, 10], rpy_deg: [180, 0, 0], opening_mm: 35,
     symmetry: {rotational: 4}}
