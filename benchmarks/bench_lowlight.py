"""Speed of the ISP low-light synthesis, against its two references.

Figures (one line each, ``name: ours X unit, peer Y unit, ratio Z``):

* ``isp_crop_256x192``: time of :func:`isp.apply` on a 256x192 uint8 crop
  (what ``RandomLowLight`` sees) against the straightforward numpy
  implementation of the same chain, :func:`isp.apply_reference`: both get the
  same ``--crops`` calls (the same crop and parameter sequence), interleaved
  call by call after one warm-up call each; the median over all calls with its
  IQR. Goal: ours median <= 1 ms.
* ``converter_640x480``: throughput of the offline converter's per-image work
  (decode + synthesise + encode + atomic write, ``twin.convert_one_isp``) in
  ``--workers`` processes, against the decode + encode loop alone (the I/O
  bound) in the same number of processes. Goal: ours >= 100 img/s on 2 cores.
* ``converter_640x480_numpy``: the same per-image work in one process, ours
  against the numpy reference chain.

The converter figures use the shared protocol (benchmarks/protocol.py): one
warm-up pass each, then ``--rounds`` interleaved passes; the median
throughput over all passes with its min-max.

CycleGAN-Turbo's published speed (0.29 s/img on an A6000, img2img-turbo's
README) is printed as a comment for comparison; it is not run here.

Usage::

    python benchmarks/bench_lowlight.py [--quick] [--workers 2] [--images 200] [--rounds 3]
"""
import argparse
import multiprocessing as mp
import os
import os.path as osp
import sys
import tempfile

import cv2
import numpy as np

sys.path.insert(0, osp.dirname(osp.abspath(__file__)))  # benchmarks/protocol.py
from protocol import interleaved, load_average, rate_line, ratio_line  # noqa: E402


def coco_like_jpeg(rng, w=640, h=480, quality=90):
    """A JPEG with COCO-like content and size: shapes, blur and texture."""
    img = np.empty((h, w, 3), np.uint8)
    img[:] = rng.integers(40, 200, 3)
    for _ in range(12):
        c = tuple(int(v) for v in rng.integers(0, 256, 3))
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        if rng.random() < 0.5:
            cv2.rectangle(img, (x0, y0), (x0 + int(rng.integers(20, 300)),
                                          y0 + int(rng.integers(20, 300))), c, -1)
        else:
            cv2.circle(img, (x0, y0), int(rng.integers(10, 120)), c, -1)
    img = cv2.GaussianBlur(img, (0, 0), 2.0)
    tex = rng.normal(0, 8, img.shape)
    img = np.clip(img + tex, 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode('.jpg', img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


def bench_crop(n):
    """Per-call timings of ours and the reference on the same ``n`` calls.

    Call i of each uses the same crop, parameters and noise seed; the calls
    alternate (benchmarks/protocol.py), so a slow spell of the shared machine
    hits both.
    """
    from lowlight_mm.lowlight import isp
    rng = np.random.default_rng(0)
    crop = cv2.GaussianBlur(rng.integers(0, 256, (256, 192, 3), dtype=np.uint8),
                            (0, 0), 1.5)
    params = [isp.sample_params(isp.derive_rng(0, i)) for i in range(n + 1)]
    calls = dict(ours=0, peer=0)

    def call(name, fn):
        def run():
            i = calls[name] % len(params)
            calls[name] += 1
            return fn(crop, params[i], isp.derive_rng(1, i), 'bgr')
        return run

    return interleaved(dict(ours=call('ours', isp.apply),
                            peer=call('peer', isp.apply_reference)), n, warmup=1)


def _io_only(task):
    _, name = task
    from lowlight_mm.lowlight import twin
    cfg = twin._WORKER
    img, _ = twin.read_image(osp.join(cfg['img_dir'], name))
    data = twin.encode_image(img, name, cfg['jpeg_quality'])
    twin.atomic_write_bytes(osp.join(cfg['out_img_dir'], name), data)
    return name


def _numpy_chain(task):
    image_id, name = task
    from lowlight_mm.lowlight import isp, twin
    cfg = twin._WORKER
    img, _ = twin.read_image(osp.join(cfg['img_dir'], name))
    params = isp.sample_params(isp.derive_rng(cfg['seed'], image_id))
    out = isp.apply_reference(img, params, isp.derive_rng(cfg['seed'], image_id,
                                                          'noise'), 'bgr')
    data = twin.encode_image(out, name, cfg['jpeg_quality'])
    twin.atomic_write_bytes(osp.join(cfg['out_img_dir'], name), data)
    return name


def run_pass(fn, tasks, workers, cfg):
    """``fn`` on every task, in one process or a ``workers``-process pool (timed by the caller)."""
    from lowlight_mm.lowlight import twin
    if workers == 1:
        twin.init_worker(cfg)
        for task in tasks:
            fn(task)
    else:
        with mp.get_context('fork').Pool(workers, twin.init_worker,
                                          (cfg, )) as pool:
            for _ in pool.imap_unordered(fn, tasks, chunksize=4):
                pass


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--quick', action='store_true', help='small sizes (smoke run)')
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--images', type=int, default=None,
                   help='converter images (default 200, quick 16)')
    p.add_argument('--crops', type=int, default=None,
                   help='crop calls of each contender (default 300, quick 30)')
    p.add_argument('--rounds', type=int, default=None,
                   help='timed converter passes of each contender (default 3, quick 1)')
    args = p.parse_args(argv)
    n_img = args.images or (16 if args.quick else 200)
    n_crop = args.crops or (30 if args.quick else 300)
    args.rounds = args.rounds or (1 if args.quick else 3)
    cv2.setNumThreads(1)
    from lowlight_mm.lowlight import twin

    print(f'# {load_average()}', flush=True)
    t = bench_crop(n_crop)
    ratio_line('isp_crop_256x192', t['ours'], t['peer'], 1e3, 'ms', spread='IQR',
               note=f'median of {n_crop} calls each, alternating; peer numpy_reference; '
                    'goal: ours <= 1 ms')

    with tempfile.TemporaryDirectory() as tmp:
        src = osp.join(tmp, 'src')
        os.makedirs(src)
        rng = np.random.default_rng(0)
        names = [f'{i:012d}.jpg' for i in range(n_img)]
        for n in names:
            with open(osp.join(src, n), 'wb') as f:
                f.write(coco_like_jpeg(rng))
        tasks = list(enumerate(names))

        def cfg(out):
            return dict(img_dir=src, out_img_dir=osp.join(tmp, out), seed=0,
                        preset='default', ranges={}, jpeg_quality=95)

        t = interleaved(dict(
            ours=lambda: run_pass(twin.convert_one_isp, tasks, args.workers, cfg('ours')),
            peer=lambda: run_pass(_io_only, tasks, args.workers, cfg('io'))),
            args.rounds, warmup=1)
        rate_line('converter_640x480', t['ours'], t['peer'], n_img, 'img/s',
                  note=f'{args.workers} workers each; peer decode_encode_only; '
                       'goal: ours >= 100 img/s on 2 cores')
        sub = tasks[:max(4, n_img // 8)]
        t = interleaved(dict(
            ours=lambda: run_pass(twin.convert_one_isp, sub, 1, cfg('ours1')),
            peer=lambda: run_pass(_numpy_chain, sub, 1, cfg('np1'))),
            args.rounds, warmup=1)
        rate_line('converter_640x480_numpy', t['ours'], t['peer'], len(sub), 'img/s',
                  note='1 process each; peer numpy_reference_chain')
    print(f'# {load_average()}')
    print('# published: CycleGAN-Turbo day2night 0.29 s/img = 3.4 img/s on an '
          'A6000 GPU (img2img-turbo README); not run here')
    return 0


if __name__ == '__main__':
    sys.exit(main())
