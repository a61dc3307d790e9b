"""Speed of the ISP low-light synthesis, against its two references.

Figures (one line each, ``name: ours X unit, peer Y unit, ratio Z``):

* ``isp_crop_256x192``: time of :func:`isp.apply` on a 256x192 uint8 crop
  (what ``RandomLowLight`` sees) against the straightforward numpy
  implementation of the same chain, :func:`isp.apply_reference`: both get the
  same ``--crops`` calls (the same crop and parameter sequence), interleaved
  call by call after one warm-up call each; the median over all calls with its
  IQR. Goal: ours median <= 1 ms.
* ``random_low_light_256x192_{default,arid}``: the whole per-sample work of
  ``RandomLowLight`` (seeding, drawing, the exposure of a target preset, the
  ISP) on 256x192 crops of real photographs (scikit-image's bundled ones),
  against the same work with :func:`isp.apply_reference`; calls alternate
  as above. Goals: default <= 0.75 ms, arid <= 1 ms.
* the three crop rows again as ``..._block<B>``, with ``--block`` calls of
  a contender in a row instead of one (the same blocks for both): called
  right after the peer, whose float64 temporaries evict our data from the
  cache, ours runs slower than among a pipeline's lighter transforms; both
  protocols are printed, side by side.
* ``converter_640x480_{default,arid}``: throughput of the offline
  converter's per-image work (decode + synthesise + encode + atomic write,
  ``twin.convert_one_isp``) in ``--workers`` processes, against the decode +
  encode loop alone (the I/O bound) in the same number of processes, all
  three interleaved in one run. The JPEGs are 640x480 windows of real
  photographs (``--jpegs photos``, the default) or COCO-like drawings
  (``--jpegs synthetic``). Goals: default >= 0.45 of the bound, arid >= 100
  img/s on 2 cores.
* ``converter_640x480_default_vs_twin_io``: the same ``default`` passes
  against a fourth contender of the same run, ``twin_io``: decode the
  source, then encode and write the twin ``convert_one_isp`` writes (the
  same bytes; made beforehand in the parent), the bound a free synthesis
  would meet; and ``twin_io_vs_decode_encode_only``, that bound against the
  decode + encode peer: a JPEG of a noisy night twin takes longer to encode
  than one of the day photo. No goals; they say how much of the gap to the
  decode + encode bound no synthesis speed can close.
* ``converter_640x480_numpy``: the same per-image work in one process, ours
  against the numpy reference chain.

The converter figures use the shared protocol (benchmarks/protocol.py): one
warm-up pass each, then ``--rounds`` interleaved passes; the median
throughput over all passes with its min-max.

CycleGAN-Turbo's published speed (0.29 s/img on an A6000, img2img-turbo's
README) is printed as a comment for comparison; it is not run here.

Usage::

    python benchmarks/bench_lowlight.py [--quick] [--workers 2] [--images 200] [--rounds 3]
        [--crops 300] [--block 10] [--jpegs photos|synthetic]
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


def photo_crops(n, h=256, w=192):
    """``n`` (h, w, 3) uint8 BGR crops of scikit-image's bundled colour
    photos (random windows, resized to the crop size as TopdownAffine
    would)."""
    from skimage import data
    photos = [data.astronaut(), data.chelsea(), data.coffee(), data.rocket(),
              data.immunohistochemistry(), data.retina(), data.hubble_deep_field(),
              *data.stereo_motorcycle()[:2]]
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        img = photos[i % len(photos)]
        ch = int(rng.integers(img.shape[0] // 3, img.shape[0] + 1))
        cw = min(img.shape[1], max(8, round(ch * w / h)))
        y, x = int(rng.integers(0, img.shape[0] - ch + 1)), int(rng.integers(0, img.shape[1] - cw + 1))
        crop = cv2.resize(img[y:y + ch, x:x + cw, ::-1], (w, h), interpolation=cv2.INTER_AREA)
        out.append(np.ascontiguousarray(crop))
    return out


def photo_jpeg(rng, photos, w=640, h=480, quality=90):
    """A JPEG of a random window of a real photograph, resized to w x h."""
    img = photos[int(rng.integers(len(photos)))]
    s = min(img.shape[0] / h, img.shape[1] / w)
    f = float(rng.uniform(0.5, 1.0)) * s
    ch, cw = max(8, int(h * f)), max(8, int(w * f))
    y, x = int(rng.integers(0, img.shape[0] - ch + 1)), int(rng.integers(0, img.shape[1] - cw + 1))
    win = cv2.resize(img[y:y + ch, x:x + cw, ::-1], (w, h), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode('.jpg', win, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


def in_blocks(calls, n, block):
    """Per-call timings of each of ``calls`` (name -> zero-argument
    callable), ``n`` timed calls each, on benchmarks/protocol.py's
    interleaved protocol with ``block`` calls of a contender in a row (one
    warm-up block each first). ``block=1`` alternates call by call: then
    each of our calls follows one of the peer's, whose float64 temporaries
    push our data out of the cache; a training pipeline's other transforms
    do that less. Every contender gets the same blocks."""
    times = {k: [] for k in calls}

    def run(name):
        def f():
            for _ in range(block):
                t0 = time.perf_counter()
                calls[name]()
                times[name].append(time.perf_counter() - t0)
        return f

    out = interleaved({k: run(k) for k in calls}, -(-n // block), warmup=1)
    for k in calls:
        out[k].times = times[k][block:block + n]  # the warm-up block left out
    return out


def bench_transform(n, preset, block=1):
    """Per-call timings of RandomLowLight's per-sample work, ours against
    the same steps with the numpy reference chain, on the same ``n`` crops
    and sample keys, alternating in blocks of ``block`` calls."""
    from lowlight_mm.datasets.transforms import RandomLowLight
    crops = photo_crops(n + 1)
    t = RandomLowLight(preset=preset, seed=0)
    calls = dict(ours=0)

    def ours():
        i = calls['ours'] % len(crops)
        calls['ours'] += 1
        return t.transform(dict(img=crops[i], img_id=i, id=i))['img']

    return in_blocks(dict(ours=ours, peer=_reference_peer(crops, preset)), n, block)


def _reference_peer(crops, preset):
    """The peer of the crop rows: RandomLowLight's steps at ``preset`` with
    the numpy reference chain, on crop ``i`` with sample keys ``(i, i)`` at
    its i-th call."""
    from lowlight_mm.lowlight import isp
    calls = [0]

    def peer():
        i = calls[0] % len(crops)
        calls[0] += 1
        params = isp.sample_params(isp.derive_rng(0, i), preset=preset)
        return isp.apply_reference(crops[i], params, isp.derive_rng(0, i, i, 'noise'), 'bgr')
    return peer


def _floor_setup(crops, seed=0):
    """What :func:`floor_call` needs for each crop, made before any timing:
    RandomLowLight's ``default`` parameters for sample ``(i, i)``, the chain's
    constants, both LUTs (the output LUT whole) and the noise view."""
    from lowlight_mm.lowlight import isp
    ready = []
    for i, img in enumerate(crops):
        params = isp.sample_params(isp.derive_rng(seed, i))
        c = isp._chain_constants(params, 'bgr', img.dtype)
        assert c['path'] == 'index', c['path']
        lut_in = isp._input_lut(c['gamma']).copy()
        noise = isp.normal_noise(isp.derive_rng(seed, i, i, 'noise'), img.size).reshape(img.shape)
        ready.append((img, c, lut_in, int(np.searchsorted(lut_in, c['bound'])),
                      isp._output_lut(c['gamma']).copy(), noise))
    return ready


def floor_call(img, c, lut_in, level, lut_out, noise, scratch):
    """The pixel passes of ``RandomLowLight(preset='default')`` on a uint8
    crop, and nothing else: the same cv2/numpy calls on the same arrays as
    isp.apply's 'index' path, with the parameters, constants, LUTs and noise
    made beforehand (:func:`_floor_setup`), the highlight rows found and
    their gray computed but no pixel's gains fixed (about 40 % of the photo
    crops have such pixels: 61 of their 49 152 on average, at most 947), and
    the top-level clip left out. It equals ours' output wherever no pixel
    passes the highlight point. The time of any
    byte-identical implementation built from these passes is at least this."""
    from lowlight_mm.lowlight import isp
    lin = cv2.LUT(img, lut_in, dst=scratch['lin'])
    rows = np.flatnonzero(img.reshape(img.shape[0], -1).max(axis=1) >= level) \
        if level <= 255 else ()
    x = cv2.transform(lin, c['m1'], dst=scratch['x'])
    if len(rows):
        gray = cv2.transform(lin[int(rows[0]):int(rows[-1]) + 1], c['gray_w'])
        np.flatnonzero(gray > isp._INFLECTION)
    std = cv2.addWeighted(x, c['shot'], x, 0.0, c['read'], dst=scratch['lin'])
    cv2.sqrt(std, std)
    cv2.accumulateProduct(std, noise, x)
    q = cv2.addWeighted(x, c['levels'], x, 0.0, 0.0, dtype=cv2.CV_16U, dst=scratch['q'])
    idx = cv2.transform(q, c['m2_u16'], dst=q)
    cv2.minMaxLoc(idx.reshape(idx.shape[0], -1))
    return np.take(lut_out, idx, mode='wrap', out=np.empty(img.shape, np.uint8))


def bench_floor(n, block=1):
    """Per-call timings of :func:`floor_call` against the numpy reference
    chain of ``bench_transform(n, 'default')``'s peer, on the same crops and
    sample keys, on the same protocol."""
    crops = photo_crops(n + 1)
    ready = _floor_setup(crops)
    shape = crops[0].shape
    scratch = dict(lin=np.empty(shape, np.float32), x=np.empty(shape, np.float32),
                   q=np.empty(shape, np.uint16))
    calls = dict(ours=0)

    def ours():
        i = calls['ours'] % len(crops)
        calls['ours'] += 1
        return floor_call(*ready[i], scratch)

    return in_blocks(dict(ours=ours, peer=_reference_peer(crops, 'default')), n, block)


def bench_crop(n, block=1):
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

    return in_blocks(dict(ours=call('ours', isp.apply),
                          peer=call('peer', isp.apply_reference)), n, block)


def _read(name):
    """The worker's settings and its source image ``name``, decoded."""
    from lowlight_mm.lowlight import twin
    cfg = twin._WORKER
    return cfg, twin.read_image(osp.join(cfg['img_dir'], name))[0]


def _write(img, name, cfg):
    """Encode ``img`` as the converter does and write it atomically."""
    from lowlight_mm.lowlight import twin
    twin.atomic_write_bytes(osp.join(cfg['out_img_dir'], name),
                            twin.encode_image(img, name, cfg['jpeg_quality']))


def _io_only(task):
    _, name = task
    cfg, img = _read(name)
    _write(img, name, cfg)
    return name


# The twins of the converter's 'default' contender, made in the parent before
# the pools fork (their pages are shared): _twin_io encodes them.
_TWINS = {}


def make_twins(tasks, img_dir, seed=0):
    """Fill ``_TWINS`` with the 'default' twin of every ``(image_id, name)``
    task: the arrays ``convert_one_isp`` at ``seed`` encodes."""
    from lowlight_mm.lowlight import isp, twin
    _TWINS.clear()
    for image_id, name in tasks:
        img, _ = twin.read_image(osp.join(img_dir, name))
        _TWINS[image_id] = isp.synthesize(img, seed, image_id, channel_order='bgr')[0]


def _twin_io(task):
    """The converter's I/O with the synthesis made beforehand: decode the
    source, encode the twin ``convert_one_isp`` writes for it (the same
    array) and write it atomically. A JPEG of a noisy night twin takes
    longer to encode than one of the day photo, so this is the bound a free
    synthesis would meet."""
    image_id, name = task
    cfg, _ = _read(name)
    _write(_TWINS[image_id], name, cfg)
    return name


def _numpy_chain(task):
    image_id, name = task
    from lowlight_mm.lowlight import isp
    cfg, img = _read(name)
    params = isp.sample_params(isp.derive_rng(cfg['seed'], image_id))
    out = isp.apply_reference(img, params, isp.derive_rng(cfg['seed'], image_id,
                                                          'noise'), 'bgr')
    _write(out, name, cfg)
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
    p.add_argument('--block', type=int, default=10,
                   help='the crop rows again with this many calls of a contender in a row '
                        '(1: only call by call)')
    p.add_argument('--rounds', type=int, default=None,
                   help='timed converter passes of each contender (default 3, quick 1)')
    p.add_argument('--jpegs', choices=('photos', 'synthetic'), default='photos',
                   help="the converter's JPEGs: windows of real photographs "
                        "(scikit-image's) or COCO-like drawings")
    args = p.parse_args(argv)
    n_img = args.images or (16 if args.quick else 200)
    n_crop = args.crops or (30 if args.quick else 300)
    args.rounds = args.rounds or (1 if args.quick else 3)
    cv2.setNumThreads(1)
    from lowlight_mm.lowlight import twin

    if args.block < 1:
        p.error('--block must be >= 1')
    print(f'# knobs: crops={n_crop} (256x192) crop blocks={sorted({1, args.block})} (calls of a '
          f'contender in a row, one warm-up block each) images={n_img} (640x480 JPEG q90 '
          f'{args.jpegs} in, q95 out) workers={args.workers} rounds={args.rounds} warmup=1 '
          f'cv2 threads=1 OMP_NUM_THREADS={os.environ.get("OMP_NUM_THREADS")}', flush=True)
    print(f'# {load_average()}', flush=True)
    # each crop row twice: alternating call by call (the rows' names as
    # before), then in blocks of --block calls (the names + _block<B>)
    for block in sorted({1, args.block}):
        tail = '' if block == 1 else f'_block{block}'
        how = 'alternating' if block == 1 else f'alternating in blocks of {block} calls'
        t = bench_crop(n_crop, block)
        ratio_line(f'isp_crop_256x192{tail}', t['ours'], t['peer'], 1e3, 'ms', spread='IQR',
                   note=f'median of {n_crop} calls each, {how}; isp.apply on a blurred-noise '
                        'crop; peer numpy_reference; goal: ours <= 1 ms')
        for preset, goal in (('default', 0.75), ('arid', 1.0)):
            t = bench_transform(n_crop, preset, block)
            ratio_line(f'random_low_light_256x192_{preset}{tail}', t['ours'], t['peer'], 1e3,
                       'ms', spread='IQR', note=f'median of {n_crop} calls each, {how}; photo '
                       f'crops; peer the same steps with numpy_reference; goal: ours <= {goal} ms')
        t = bench_floor(n_crop, block)
        ratio_line(f'pixel_floor_256x192_default{tail}', t['ours'], t['peer'], 1e3, 'ms',
                   spread='IQR', note=f'median of {n_crop} calls each, {how}; ours: the pixel '
                   'passes of random_low_light_256x192_default alone (the same cv2/numpy calls, '
                   'parameters, constants, LUTs and noise made beforehand); peer as there')

    with tempfile.TemporaryDirectory() as tmp:
        src = osp.join(tmp, 'src')
        os.makedirs(src)
        rng = np.random.default_rng(0)
        names = [f'{i:012d}.jpg' for i in range(n_img)]
        if args.jpegs == 'photos':
            from skimage import data
            photos = [data.astronaut(), data.chelsea(), data.coffee(), data.rocket(),
                      data.immunohistochemistry(), data.retina(), data.hubble_deep_field(),
                      *data.stereo_motorcycle()[:2]]
        for n in names:
            with open(osp.join(src, n), 'wb') as f:
                f.write(photo_jpeg(rng, photos) if args.jpegs == 'photos' else coco_like_jpeg(rng))
        tasks = list(enumerate(names))

        def cfg(out, preset='default'):
            return dict(img_dir=src, out_img_dir=osp.join(tmp, out), seed=0,
                        preset=preset, ranges={}, jpeg_quality=95)

        make_twins(tasks, src)
        t = interleaved(dict(
            default=lambda: run_pass(twin.convert_one_isp, tasks, args.workers, cfg('ours')),
            arid=lambda: run_pass(twin.convert_one_isp, tasks, args.workers,
                                  cfg('ours_arid', 'arid')),
            peer=lambda: run_pass(_io_only, tasks, args.workers, cfg('io')),
            twin_io=lambda: run_pass(_twin_io, tasks, args.workers, cfg('twin_io'))),
            args.rounds, warmup=1)
        for _, name in tasks:  # twin_io wrote ours' bytes, or it timed something else
            with open(osp.join(tmp, 'ours', name), 'rb') as a, \
                    open(osp.join(tmp, 'twin_io', name), 'rb') as b:
                if a.read() != b.read():
                    raise RuntimeError(f'twin_io wrote other bytes than ours for {name}')
        for preset, goal in (('default', 'ours >= 0.45 of peer'),
                             ('arid', 'ours >= 100 img/s on 2 cores')):
            rate_line(f'converter_640x480_{preset}', t[preset], t['peer'], n_img, 'img/s',
                      note=f'{args.workers} workers each, 4 contenders interleaved; peer '
                           f'decode_encode_only; goal: {goal}')
        rate_line('converter_640x480_default_vs_twin_io', t['default'], t['twin_io'], n_img,
                  'img/s', note=f'{args.workers} workers each, the same run; peer '
                  'decode + encode of the default twins made beforehand (the bound of a free '
                  'synthesis); no goal')
        rate_line('twin_io_vs_decode_encode_only', t['twin_io'], t['peer'], n_img, 'img/s',
                  note='the same run; what encoding the night twin instead of the day photo '
                       'costs the I/O bound')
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
