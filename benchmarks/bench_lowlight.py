"""Speed of the ISP low-light synthesis, against its two references.

Figures (one line each, ``name: ours X unit, peer Y unit, ratio Z``):

* ``isp_crop_256x192``: median time of :func:`isp.apply` on a 256x192 uint8
  crop (what ``RandomLowLight`` sees), best of 3 alternating rounds, against the straightforward numpy
  implementation of the same chain, :func:`isp.apply_reference`. Goal:
  ours <= 1 ms.
* ``converter_640x480``: throughput of the offline converter's per-image work
  (decode + synthesise + encode + atomic write, ``twin.convert_one_isp``) in
  ``--workers`` processes, against the decode + encode loop alone (the I/O
  bound) in the same number of processes. Goal: ours >= 100 img/s on 2 cores.
* ``converter_640x480_numpy``: the same per-image work in one process, ours
  against the numpy reference chain.

CycleGAN-Turbo's published speed (0.29 s/img on an A6000, img2img-turbo's
README) is printed as a comment for comparison; it is not run here.

Usage::

    python benchmarks/bench_lowlight.py [--quick] [--workers 2] [--images 200]
"""
import argparse
import multiprocessing as mp
import os
import os.path as osp
import sys
import tempfile
import time

import cv2
import numpy as np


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


def median_ms(fn, n):
    fn(0)
    ts = []
    for i in range(n):
        t = time.perf_counter()
        fn(i)
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)) * 1e3


def bench_crop(n, rounds=3):
    """Median ms per crop, ours and the reference, the best of ``rounds``.

    The rounds alternate ours and the reference, so a slow spell of the
    (shared, virtual) machine hits both; the best round's median is kept
    for each, as timeit keeps its best repeat.
    """
    from lowlight_mm.lowlight import isp
    rng = np.random.default_rng(0)
    crop = cv2.GaussianBlur(rng.integers(0, 256, (256, 192, 3), dtype=np.uint8),
                            (0, 0), 1.5)
    params = [isp.sample_params(isp.derive_rng(0, i)) for i in range(n)]
    m = max(5, n // 10)
    ours, peer = [], []
    for _ in range(rounds):
        ours.append(median_ms(lambda i: isp.apply(crop, params[i % n],
                                                  isp.derive_rng(1, i), 'bgr'), n))
        peer.append(median_ms(lambda i: isp.apply_reference(crop, params[i % n],
                                                            isp.derive_rng(1, i), 'bgr'), m))
    return min(ours), min(peer), ours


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


def throughput(fn, tasks, workers, cfg):
    from lowlight_mm.lowlight import twin
    t = time.perf_counter()
    if workers == 1:
        twin.init_worker(cfg)
        for task in tasks:
            fn(task)
    else:
        with mp.get_context('fork').Pool(workers, twin.init_worker,
                                          (cfg, )) as pool:
            for _ in pool.imap_unordered(fn, tasks, chunksize=4):
                pass
    return len(tasks) / (time.perf_counter() - t)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--quick', action='store_true', help='small sizes (smoke run)')
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--images', type=int, default=None,
                   help='converter images (default 200, quick 16)')
    p.add_argument('--crops', type=int, default=None,
                   help='crop repetitions (default 300, quick 30)')
    args = p.parse_args(argv)
    n_img = args.images or (16 if args.quick else 200)
    n_crop = args.crops or (30 if args.quick else 300)
    cv2.setNumThreads(1)
    from lowlight_mm.lowlight import twin

    ours, peer, rounds = bench_crop(n_crop)
    print(f'isp_crop_256x192: ours {ours:.3f} ms, peer numpy_reference '
          f'{peer:.3f} ms, ratio {peer / ours:.1f}  (best of 3 rounds; ours per round: '
          f'{", ".join(f"{r:.3f}" for r in rounds)} ms)')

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

        # Interleave and repeat so shared-core noise hits both sides alike.
        ours_r, io_r = [], []
        for rep in range(1 if args.quick else 2):
            io_r.append(throughput(_io_only, tasks, args.workers, cfg('io')))
            ours_r.append(throughput(twin.convert_one_isp, tasks, args.workers,
                                     cfg('ours')))
        ours, io = max(ours_r), max(io_r)
        print(f'converter_640x480: ours {ours:.1f} img/s, peer '
              f'decode_encode_only {io:.1f} img/s, ratio {ours / io:.2f} '
              f'({args.workers} workers)')
        sub = tasks[:max(4, n_img // 8)]
        ours1 = throughput(twin.convert_one_isp, sub, 1, cfg('ours1'))
        np1 = throughput(_numpy_chain, sub, 1, cfg('np1'))
        print(f'converter_640x480_numpy: ours {ours1:.1f} img/s, peer '
              f'numpy_reference_chain {np1:.1f} img/s, ratio {ours1 / np1:.1f} '
              '(1 process)')
    print('# published: CycleGAN-Turbo day2night 0.29 s/img = 3.4 img/s on an '
          'A6000 GPU (img2img-turbo README); not run here')
    return 0


if __name__ == '__main__':
    sys.exit(main())
