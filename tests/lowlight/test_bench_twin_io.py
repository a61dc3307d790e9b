"""benchmarks/bench_lowlight.py's ``twin_io`` contender does the converter's
I/O on the converter's own twins: the files it writes are the bytes
``twin.convert_one_isp`` writes for the same images, and not those of the
day photos (which the decode + encode peer writes)."""
import os
import os.path as osp
import sys

import numpy as np

from lowlight_mm.lowlight import twin

sys.path.insert(0, osp.join(osp.dirname(__file__), '..', '..', 'benchmarks'))
import bench_lowlight  # noqa: E402


def test_twin_io_writes_the_converters_bytes(tmp_path):
    from skimage import data
    src = tmp_path / 'src'
    src.mkdir()
    rng = np.random.default_rng(3)
    photos = [data.astronaut(), data.coffee()]
    tasks = [(i, f'{i:012d}.jpg') for i in (5, 17, 40)]
    for _, name in tasks:
        (src / name).write_bytes(bench_lowlight.photo_jpeg(rng, photos))
    written = {}
    for out, fn in (('ours', twin.convert_one_isp), ('twin_io', bench_lowlight._twin_io),
                    ('io', bench_lowlight._io_only)):
        os.makedirs(tmp_path / out)
        cfg = dict(img_dir=str(src), out_img_dir=str(tmp_path / out), seed=0,
                   preset='default', ranges={}, jpeg_quality=95)
        with twin.in_process_worker(cfg):
            if out == 'twin_io':
                bench_lowlight.make_twins(tasks, str(src))
            for task in tasks:
                fn(task)
        written[out] = [(tmp_path / out / name).read_bytes() for _, name in tasks]
    assert written['twin_io'] == written['ours']
    for day, night in zip(written['io'], written['ours']):
        assert day != night
    bench_lowlight._TWINS.clear()
