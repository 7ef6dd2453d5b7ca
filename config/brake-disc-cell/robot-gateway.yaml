# The gateway's limits match the robot's reach in this cell (see sim.yaml).
workspace: {min: [-1, -1, -0.8], max: [1, 1, 1.5]}   # m, flange origin, robot base frame
