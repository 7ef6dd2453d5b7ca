# binpick-detector's settings for the brake-disc cell's piles (binpick-detector --help lists
# every key). `binpick cell run` gives each service the <service>.yaml beside cell.yaml.
search:
  # On a pile a part's edges lie against other parts as often as against the floor, so their
  # contrast flips; and most parts lie askew. Measured with `binpick eval bins --bins 3
  # --parts 20` (wheel hubs, seeds 1-3): 11 of 60 parts picked with polarity used and rigid
  # matching, 23 with polarity ignored, 31 ignored and fitted up to 35 degrees askew.
  polarity: ignore
  max_tilt_deg: 35
