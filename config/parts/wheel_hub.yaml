# Wheel hub of the reference cell (DESIGN §7). Part files are millimetres and degrees.
#
# Schema (every key below is checked; unknown keys are errors):
#   name, kind: stepped_disc | rod, and the section of that kind (see also connecting_rod.yaml)
#   stepped_disc: coaxial steps stacked from z = 0 up, each narrower than the one below,
#     a through bore on the axis and optional through holes on a circle. The holes must lie
#     within one step's ring; they pass through that step and every step below it.
#   density_kg_m3 or mass_kg (exactly one); look (optional renderer hints, 0..1 / exponent);
#   mesh.max_chord_error_mm (optional, default 0.05); collision.ring_segments (default 16):
#   boxes in the largest ring; smaller rings get as few as keep their corners as close.
#   features: what the pose estimator finds, at least 3 non-collinear. Either derived from
#     the geometry (`from: bore`, `from: hole` + `index` from 0; circles on the top face the
#     hole opens into, normal +z, or with `face: bottom` on the bottom face, z = 0, normal -z,
#     which a part lying upside down shows) or given: position_mm, normal, radius_mm (circles).
#   grasps: tool frame in the part frame (position_mm, rpy_deg about fixed x, y, z; tool z
#     is the approach direction), opening_mm, symmetry: none | {rotational: n} about part z.
# Part frame: z on the axis, z = 0 on the bottom face, hole 0 at phase_deg from +x.
name: wheel_hub
kind: stepped_disc
stepped_disc:
  bore_diameter_mm: 55
  steps:
    - {diameter_mm: 130, height_mm: 12}   # flange
    - {diameter_mm: 70, height_mm: 35}    # hub
  hole_circle: {diameter_mm: 100, count: 5, hole_diameter_mm: 13, phase_deg: 0}
density_kg_m3: 7850   # forged steel
look: {albedo: 0.55, specular: 0.6, shininess: 40}
features:
  - {id: bore, kind: circle, from: bore}
  - {id: hole_0, kind: circle, from: hole, index: 0}
  - {id: hole_1, kind: circle, from: hole, index: 1}
  - {id: hole_2, kind: circle, from: hole, index: 2}
  - {id: hole_3, kind: circle, from: hole, index: 3}
  - {id: hole_4, kind: circle, from: hole, index: 4}
  # Upside down the hub shows its flange's bottom face, bore and holes in one
  # plane; the bore tells the faces apart (from the top it is 35 mm above the holes).
  - {id: bore_bottom, kind: circle, from: bore, face: bottom}
  - {id: hole_0_bottom, kind: circle, from: hole, index: 0, face: bottom}
  - {id: hole_1_bottom, kind: circle, from: hole, index: 1, face: bottom}
  - {id: hole_2_bottom, kind: circle, from: hole, index: 2, face: bottom}
  - {id: hole_3_bottom, kind: circle, from: hole, index: 3, face: bottom}
  - {id: hole_4_bottom, kind: circle, from: hole, index: 4, face: bottom}
grasps:
  # Parallel jaws on the hub's outside, from above.
  - {id: hub_outside, position_mm: [0, 0, 32], rpy_deg: [180, 0, 0], opening_mm: 80,
     symmetry: {rotational: 5}}
  # Jaws opening inside the bore.
  - {id: bore_inside, position_mm: [0, 0, 37], rpy_deg: [180, 0, 0], opening_mm: 50,
     symmetry: {rotational: 5}}
  # Upside down, the jaws open inside the bore from the flange's underside (tool z along the
  # part's z, which then points down).
  - {id: bore_inside_upside_down, position_mm: [0, 0, 10], rpy_deg: [0, 0, 0], opening_mm: 50,
     symmetry: {rotational: 5}}
  # Tipped onto its rim (leaning on a neighbour or a wall), the hub is gripped by its
  # flange from above: jaws across the flange's thickness (tool y along the part's z), 10 mm
  # in from its edge, the approach towards the axis (tool z = -x), anywhere round the rim.
  - {id: flange_rim, position_mm: [55, 0, 6], rpy_deg: [90, 0, -90], opening_mm: 30,
     symmetry: {rotational: 24}}
