"""lowlight_mm.testing: generators of synthetic test and benchmark data.

Nothing here is used by the package itself; the tests and benchmarks build
their inputs from it, so that nothing is downloaded. numpy and cv2.

* :mod:`.poses`: pose tracks, written in the files AlphaPose and MMPose emit;
* :mod:`.videos`: toy-world videos with chosen actors (crossings, walks) and
  their ground truth, for the video tools. (The demo's randomised well-lit and
  dark video *sets* are a dataset: :mod:`lowlight_mm.datasets.toy_videos`.)
"""
