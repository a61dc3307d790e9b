"""benchmarks/bench_lowlight.py's pixel floor runs the same pixel passes as
RandomLowLight('default'): its output is the transform's wherever no pixel
passes the highlight point, and differs only at those pixels elsewhere (the
floor leaves their gains unfixed), so the floor row times the work the
transform's bytes need."""
import os.path as osp
import sys

import numpy as np

from lowlight_mm.datasets.transforms import RandomLowLight
from lowlight_mm.lowlight import isp

sys.path.insert(0, osp.join(osp.dirname(__file__), '..', '..', 'benchmarks'))
import bench_lowlight  # noqa: E402


def test_floor_is_the_transforms_pixels_except_at_highlights():
    crops = bench_lowlight.photo_crops(24)
    ready = bench_lowlight._floor_setup(crops)
    shape = crops[0].shape
    scratch = dict(lin=np.empty(shape, np.float32), x=np.empty(shape, np.float32),
                   q=np.empty(shape, np.uint16))
    t = RandomLowLight(seed=0)
    same = 0
    for i, crop in enumerate(crops):
        want = t.transform(dict(img=crop, img_id=i, id=i))['img']
        got = bench_lowlight.floor_call(*ready[i], scratch)
        # the highlight pixels, from the definition: the camera image's gray
        # (the column means of rgb2cam, in the image's BGR order) past 0.9
        p = isp.sample_params(isp.derive_rng(0, i))
        lin = isp.inverse_tonemap(crop[..., ::-1] / 255.0) ** p['gamma']
        gray = lin @ np.asarray(p['rgb2cam']).mean(axis=0)
        near = gray > 0.9 - 1e-4
        differ = (want != got).any(axis=2)
        assert not (differ & ~near).any(), i
        if not near.any():
            same += 1
            assert np.array_equal(want, got), i
    assert same >= 5  # the exact case is exercised
