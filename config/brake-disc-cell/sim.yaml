# binpick-sim in the brake-disc cell: the robot reaches 0.8 m below its base, down into the bin
# (its floor at -0.7 m). The gateway and the planner beside this file share this workspace.
workspace: {min: [-1, -1, -0.8], max: [1, 1, 1.5]}   # m, flange origin, robot base frame
