# binpick-sequencer's settings for the brake-disc cell (binpick-sequencer --help lists every
# key). `binpick cell run` gives each service the <service>.yaml beside cell.yaml.
#
# Before "bin empty" or "none detected", every tilted look the robot reaches: a disc leaning
# on a wall or a neighbour may come within the detector's 35° affine fit only from its side.
# From 2.1 m most tilted looks lie beyond the robot's reach and are skipped.
tilted_overviews: 6
