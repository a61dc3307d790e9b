"""The night presets' cost: converter throughput at 'arid' beside 'default',
and the calibration fit's wall time.

Figures (benchmarks/protocol.py: one warm-up each, then ``--rounds``
interleaved rounds; the median over all rounds with its min-max):

* ``converter_640x480_<preset>``: the converter's per-image work
  (``twin.convert_one_isp``: decode + synthesise + encode + atomic write) in
  ``--workers`` processes on COCO-like 640x480 JPEGs (the same images as
  benchmarks/bench_lowlight.py), each preset against the decode + encode
  loop alone. Goal: 'arid' >= 100 img/s on 2 workers.
* ``calibrate_<n>_frames``: :func:`lowlight_mm.lowlight.calibrate.calibrate`
  from footage: the stats of ``--frames`` 640x480 target frames (made with a
  known ISP setting) plus the fit on as many source images. Goal: < 30 s for
  20 frames.
* ``toyval_<preset>_seed<s>`` (``--sections toyval --toy-val ANN``): the
  pooled per-channel mean and std of the preset's twins of a toy split (as
  ``coco_to_night.py --seed s`` makes them), and their relative errors
  against :data:`lowlight_mm.lowlight.isp.ARID_STATS`. Goal at 'arid':
  mean within 10 %, std within 15 %.
* ``toyval-fit_arid_seed<s>`` (``--sections toyval-fit``): the same, with
  'arid' first fitted to the split's own images (seeds 100-103 pooled).

* ``photos_<preset>`` (``--sections photos``): the twins of the nine
  colour photos inside scikit-image (as tests/lowlight/test_target_presets.py
  makes them: seeds 0 to ``--seeds`` - 1 pooled, every photo weighing the
  same), for each preset of ``--photo-presets``: the pooled per-channel
  mean and std, their errors against the published constants, the cast
  (largest channel deviation from the channels' average) and the per-image
  mean's spread (min, median, max of each photo's channel-average mean
  against the target's). Goals at 'arid' and 'arid15': mean 10
  %, std 15 %, cast 5 %.

Usage::

    python benchmarks/bench_calibrate.py [--workers 2] [--images 200] [--rounds 3] [--frames 20]
    python benchmarks/bench_calibrate.py --sections toyval \
        --toy-val work_dirs/toy_coco/annotations/toy_val.json --seeds 5
    python benchmarks/bench_calibrate.py --sections photos --seeds 4
"""
import json
import argparse
import os
import os.path as osp
import sys
import tempfile
import time

import cv2
import numpy as np

sys.path.insert(0, osp.dirname(osp.abspath(__file__)))
from bench_lowlight import _io_only, coco_like_jpeg, run_pass  # noqa: E402
from protocol import Timing, interleaved, load_average, rate_line  # noqa: E402


def _toy_days(ann):
    with open(ann) as f:
        images = json.load(f)['images']
    img_dir = osp.join(osp.dirname(osp.dirname(ann)), 'images',
                       osp.basename(ann)[len('toy_'):-len('.json')])
    return [(im['id'], cv2.imread(osp.join(img_dir, im['file_name']))) for im in images]


def toy_val(ann, seeds, presets=('arid', 'arid15'), ranges=None, label=None):
    """Pooled mean/std of each preset's twins of the split, per seed."""
    from lowlight_mm.lowlight import isp
    days = _toy_days(ann)
    for pr in presets:
        pub = isp.ARID_STATS[pr]
        for seed in range(seeds):
            px = np.concatenate([isp.synthesize(d, seed, i, preset=pr, channel_order='bgr',
                                                **(ranges or {}))[0]
                                 .reshape(-1, 3)[:, ::-1] for i, d in days]).astype(float) / 255
            m, s = px.mean(0), px.std(0)
            em, es = m / np.asarray(pub['mean']) - 1, s / np.asarray(pub['std']) - 1
            print(f'{label or "toyval_" + pr}_seed{seed}: mean RGB {np.round(m, 4).tolist()} '
                  f'(err {np.round(em, 3).tolist()}), std RGB {np.round(s, 4).tolist()} '
                  f'(err {np.round(es, 3).tolist()}), G/((R+B)/2) {2 * m[1] / (m[0] + m[2]):.3f}  '
                  f'[{len(days)} images; goal: mean 10 %, std 15 %]', flush=True)


def sk_photos():
    """(name, RGB uint8) of scikit-image's bundled colour photos."""
    from skimage import data
    out = [(n, getattr(data, n)()) for n in
           ('astronaut', 'chelsea', 'coffee', 'rocket', 'immunohistochemistry',
            'hubble_deep_field', 'retina')]
    left, right, _ = data.stereo_motorcycle()
    return out + [('motorcycle_left', left), ('motorcycle_right', right)]


def photos(seeds, presets):
    """Pooled statistics of each preset's twins of the photos."""
    from lowlight_mm.lowlight import isp
    ims = sk_photos()
    src = np.array([im.reshape(-1, 3).mean(0) / 255 for _, im in ims])
    print(f'# {len(ims)} photos ({", ".join(n for n, _ in ims)}), source mean RGB '
          f'{np.round(src.mean(0), 3).tolist()}, per-photo channel-average mean '
          f'{src.mean(1).min():.3f}-{src.mean(1).max():.3f}; seeds 0-{seeds - 1}', flush=True)
    for pr in presets:
        pub = isp.ARID_STATS[pr.replace('-fixed', '')]
        t_mean, t_std = np.asarray(pub['mean']), np.asarray(pub['std'])
        means, variances = [], []
        for name, im in ims:
            x = np.concatenate([isp.synthesize(im, sd, name, preset=pr)[0].reshape(-1, 3)
                                for sd in range(seeds)]).astype(np.float64) / 255
            means.append(x.mean(0))
            variances.append(x.var(0))
        means, variances = np.array(means), np.array(variances)
        m = means.mean(0)
        sd_ = np.sqrt((variances + np.square(means - m)).mean(0))
        per = means.mean(1) / t_mean.mean() - 1
        cast = float(np.abs(m / m.mean() - 1).max())
        print(f'photos_{pr}: mean RGB {np.round(m, 4).tolist()} (err '
              f'{np.round(m / t_mean - 1, 3).tolist()}), std RGB {np.round(sd_, 4).tolist()} '
              f'(err {np.round(sd_ / t_std - 1, 3).tolist()}), cast {cast:.3f}; per-image '
              f'mean err min/median/max {per.min():+.3f}/{np.median(per):+.3f}/{per.max():+.3f} '
              f'(worst {ims[int(np.argmax(np.abs(per)))][0]})  [goal: mean 10 %, std 15 %, '
              f'cast 5 %]', flush=True)


def _args(argv):
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--images', type=int, default=200)
    p.add_argument('--rounds', type=int, default=3)
    p.add_argument('--frames', type=int, default=20, help='calibration target frames')
    p.add_argument('--presets', default='default,arid')
    p.add_argument('--sections', default='converter,calibrate',
                   help='comma list of converter, calibrate, toyval, toyval-fit, photos')
    p.add_argument('--photo-presets', default='arid,arid15,arid-fixed,arid15-fixed',
                   help='presets of the photos section')
    p.add_argument('--toy-val', default=None, help='toy annotation file (toyval)')
    p.add_argument('--seeds', type=int, default=5, help='toyval seeds 0..N-1')
    return p.parse_args(argv)


def toy_val_fit(ann, seeds):
    """'arid' fitted to the split's own images (seeds 100-103 pooled, draws
    the check never uses), then checked per seed: how far one seed's twins
    of these images move once the preset fits them."""
    from lowlight_mm.lowlight import calibrate as cal
    t0 = time.perf_counter()
    res = cal.calibrate('arid', [d[..., ::-1] for _, d in _toy_days(ann)],
                        preset='arid', seeds=range(100, 104))
    print(f'toyval-fit: arid fitted on the split itself in {time.perf_counter() - t0:.1f} s: '
          f'{res["ranges"]}', flush=True)
    toy_val(ann, seeds, presets=('arid', ), ranges=res['ranges'], label='toyval-fit_arid')


def converter(tmp, rng, args, presets):
    """Each preset's converter rate against the decode + encode loop alone."""
    from lowlight_mm.lowlight import twin
    src = osp.join(tmp, 'src')
    os.makedirs(src)
    names = [f'{i:012d}.jpg' for i in range(args.images)]
    for n in names:
        with open(osp.join(src, n), 'wb') as f:
            f.write(coco_like_jpeg(rng))
    tasks = list(enumerate(names))

    def cfg(out, preset):
        return dict(img_dir=src, out_img_dir=osp.join(tmp, out), seed=0,
                    preset=preset, ranges={}, jpeg_quality=95)

    contenders = {pr: (lambda pr=pr: run_pass(twin.convert_one_isp, tasks, args.workers,
                                              cfg(pr, pr))) for pr in presets}
    contenders['io'] = lambda: run_pass(_io_only, tasks, args.workers, cfg('io', 'default'))
    t = interleaved(contenders, args.rounds, warmup=1)
    for pr in presets:
        rate_line(f'converter_640x480_{pr}', t[pr], t['io'], args.images, 'img/s',
                  note=f'{args.workers} workers each; peer decode_encode_only; '
                       'goal: arid >= 100 img/s on 2 cores')


def calibration(rng, frames, rounds):
    """The fit's wall time: target frames from a known camera, sources other images."""
    from lowlight_mm.lowlight import calibrate as cal
    from lowlight_mm.lowlight import isp
    from lowlight_mm.lowlight import stats as st
    imgs = [cv2.imdecode(np.frombuffer(coco_like_jpeg(rng), np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
            for _ in range(2 * frames)]
    known = dict(darkness='loguniform', darkness_range=(0.02, 0.1), black=0.003,
                 tint=(1.1, 1.0, 0.9), chroma_nr=9, shot_range=(1e-3, 1e-2))
    target = [isp.synthesize(im, 7, i, **known)[0] for i, im in enumerate(imgs[:frames])]
    sources = imgs[frames:]
    fit = Timing('calibrate')
    for r in range(rounds + 1):  # 0: warm-up
        t0 = time.perf_counter()
        res = cal.calibrate(st.image_stats(target), sources, preset="arid")
        if r:
            fit.times.append(time.perf_counter() - t0)
    print(f'calibrate_{frames}_frames: {fit.fmt(1.0, "s")}  [target stats of '
          f'{frames} 640x480 frames + fit on {len(sources)} sources (at <= 256 px), '
          f'{res["iterations"]} rounds; within {res["within"]}; goal: < 30 s]',
          flush=True)


def main(argv=None):
    args = _args(argv)
    sections = args.sections.split(',')
    if 'photos' in sections:
        photos(args.seeds, args.photo_presets.split(','))
    if 'toyval' in sections:
        toy_val(args.toy_val, args.seeds)
    if 'toyval-fit' in sections:
        toy_val_fit(args.toy_val, args.seeds)
    if not {'converter', 'calibrate'} & set(sections):
        return 0
    cv2.setNumThreads(1)
    presets = args.presets.split(',')
    print(f'# knobs: workers={args.workers} images={args.images} (640x480 JPEG q90 in, '
          f'q95 out) rounds={args.rounds} warmup=1 presets={presets} frames={args.frames} '
          f'cv2 threads=1 OMP_NUM_THREADS={os.environ.get("OMP_NUM_THREADS")}', flush=True)
    print(f'# {load_average()}', flush=True)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        if 'converter' in sections and args.images:
            converter(tmp, rng, args, presets)
        else:
            for _ in range(args.images):  # the calibration images follow these
                coco_like_jpeg(rng)
        if 'calibrate' in sections:
            calibration(rng, args.frames, args.rounds)
    print(f'# {load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
