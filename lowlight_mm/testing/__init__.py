"""lowlight_mm.testing: generators of synthetic test and benchmark data.

Nothing here is used by the package itself; the tests and benchmarks build
their inputs from it, so that nothing is downloaded. Pure numpy.

* :mod:`.poses`: pose tracks, written in the files AlphaPose and MMPose emit.
"""
