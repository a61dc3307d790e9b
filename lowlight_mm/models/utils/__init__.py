"""Model utilities that are no models: AlphaPose checkpoint keys (:mod:`.alphapose_keys`)."""
