# The cell: one robot with a stereo camera on its flange above one bin. Millimetres and
# degrees here; metres and radians inside. Poses: position_mm [x, y, z] and rpy_deg
# [rx, ry, rz] with R = Rz(rz) * Ry(ry) * Rx(rx) (fixed axes), in the robot base frame
# unless said otherwise. This file is a brake-disc cell: the reference cell of DESIGN §7 (see
# ../cell.yaml) with a bin that holds Ø 280 mm discs and the robot on a pedestal above it.
cell_id: brake-disc-cell-1
# What `binpick cell prepare` measures and registers, and the sequencer's journal (relative
# paths from the working directory; the services' --data overrides it).
data_folder: brake-disc-cell-data
# The robot controller the gateway talks to: sim (binpick cell prepare and run start
# binpick-sim, the twin of DESIGN §7), {host: 192.168.0.10, port: 30700} over TCP, or
# {serial: /dev/ttyUSB0, baud: 460800}.
controller: sim

bin:
  # A dozen discs lie in about one and a half layers here, as twenty hubs do in the reference
  # bin; the reference bin holds only two discs flat.
  inner_size_mm: [800, 600]
  wall_height_mm: 200
  wall_thickness_mm: 10
  floor_thickness_mm: 10
  # The floor 700 mm below the robot's base: the overview (below) sees the whole bin with the
  # flange inside the robot's reach (robot-gateway.yaml and sim.yaml beside this file).
  pose: {position_mm: [650, 0, -700], rpy_deg: [0, 0, 0]}   # floor centre, z up

# The nominal stereo camera: what the data sheets say. The real rig differs; the cell uses
# calibration (config/calibration/), never these values, for measurement.
camera:
  width_px: 640
  height_px: 480
  focal_length_mm: 12
  pixel_pitch_um: 7.4
  distortion: [-0.1, 0, 0, 0, 0]   # k1, k2, p1, p2, k3 (OpenCV)
  baseline_mm: 100                 # right camera along +x of the left one, parallel axes
  hand_eye: {position_mm: [-50, 0, 80], rpy_deg: [0, 0, 0]}   # left camera in the flange

poses:
  # The 640 x 480 images span 829 x 622 mm of the floor from 2.1 m (552 x 414 mm from 1.4 m).
  overview_height_mm: 2100   # left camera above the bin floor, looking down
  # The fine views' least distance, the rig above a candidate: cell prepare sees each part
  # from further when its features do not lie whole in both images there (hub 580 mm).
  fine_distance_mm: 500

# The simulation twin's error model (DESIGN §7 defaults).
sim:
  seed: 1                    # draws the true rig and hand-eye from the nominal ones
  rig_perturbation:
    focal_px: 3
    principal_px: 2
    distortion_k1: 0.005
    extrinsic_deg: 0.2
    extrinsic_mm: 1.0
  image_noise_grey: 2
  blur_sigma_px: 0.7
  supersampling: 4
  exposure: 1.0
  robot_repeatability_mm: 0.05
  robot_repeatability_deg: 0.01
