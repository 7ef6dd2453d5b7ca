# binpick-grasp-planner in the brake-disc cell: the robot's reach (see sim.yaml), against which
# every waypoint of a plan is checked before it is offered.
workspace: {min: [-1, -1, -0.8], max: [1, 1, 1.5]}   # m, flange origin (the gateway's)
