# binpick-sequencer's settings for the reference cell (binpick-sequencer --help lists every
# key). `binpick cell run` gives each service the <service>.yaml beside cell.yaml.
#
# Before "bin empty" or "none detected", all six tilted looks (15° and 30° about the camera's
# x, 30° about its y, through the bin floor's centre; the robot refuses the one beyond
# x = 1 m, which is skipped): a wheel hub tipped over on its rim lies ~50° askew, and only a
# look from its side brings it within the detector's 35° affine fit.
tilted_overviews: 6
