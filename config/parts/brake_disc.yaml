# Brake disc of the reference cell (DESIGN §7): friction ring and hat, modelled as a solid
# stepped disc (the hat's recess underneath is not modelled). Schema: see wheel_hub.yaml.
name: brake_disc
kind: stepped_disc
stepped_disc:
  bore_diameter_mm: 70
  steps:
    - {diameter_mm: 280, height_mm: 22}   # friction ring
    - {diameter_mm: 160, height_mm: 45}   # hat
  hole_circle: {diameter_mm: 114, count: 5, hole_diameter_mm: 14, phase_deg: 0}
density_kg_m3: 7200   # grey cast iron
look: {albedo: 0.45, specular: 0.5, shininess: 30}
features:
  - {id: bore, kind: circle, from: bore}
  - {id: hole_0, kind: circle, from: hole, index: 0}
  - {id: hole_1, kind: circle, from: hole, index: 1}
  - {id: hole_2, kind: circle, from: hole, index: 2}
  - {id: hole_3, kind: circle, from: hole, index: 3}
  - {id: hole_4, kind: circle, from: hole, index: 4}
  # Upside down the disc shows its underside, which bore and holes pass through. They lie in
  # one plane either way up, so no feature tells the faces apart: the hat's rim does (upright,
  # the hat steps down to the friction ring there; the underside is flat).
  - {id: bore_bottom, kind: circle, from: bore, face: bottom}
  - {id: hole_0_bottom, kind: circle, from: hole, index: 0, face: bottom}
  - {id: hole_1_bottom, kind: circle, from: hole, index: 1, face: bottom}
  - {id: hole_2_bottom, kind: circle, from: hole, index: 2, face: bottom}
  - {id: hole_3_bottom, kind: circle, from: hole, index: 3, face: bottom}
  - {id: hole_4_bottom, kind: circle, from: hole, index: 4, face: bottom}
grasps:
  # Parallel jaws on the hat's outside, from above (for a gripper that opens that wide).
  - {id: hat_outside, position_mm: [0, 0, 47], rpy_deg: [180, 0, 0], opening_mm: 175,
     symmetry: {rotational: 5}}
  # Jaws opening inside the bore, 15 mm below the hat's top.
  - {id: bore_inside, position_mm: [0, 0, 52], rpy_deg: [180, 0, 0], opening_mm: 60,
     symmetry: {rotational: 4}}
  # Upside down, inside the bore from the underside (tool z along the part's z, which then
  # points down).
  - {id: bore_inside_upside_down, position_mm: [0, 0, 15], rpy_deg: [0, 0, 0], opening_mm: 60,
     symmetry: {rotational: 4}}
