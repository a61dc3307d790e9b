"""Make a low-light twin of a COCO-format dataset, from Python or the CLI.

:func:`convert_coco_to_night` is the whole conversion; the tool
``tools/dataset_converters/coco_to_night.py`` is a thin argparse layer over
it::

    from lowlight_mm.lowlight.convert import convert_coco_to_night
    result = convert_coco_to_night(
        'annotations/person_keypoints_val2017.json', 'val2017',
        'annotations/person_keypoints_val2017_night.json', 'val2017_night',
        backend='isp', backend_cfg=dict(preset='mild'), seed=0, workers=4)
    result.n_ok, result.failed   # converted images, failed journal records

Every output image has the file name and the size of its input, so the
annotations carry over unchanged. The output annotation file is the input's,
with one addition (``info['night_synthesis']``: backend, version, seed,
settings) and without the images that failed (and their annotations).

Next to the output images:

* ``manifest.jsonl``: one line per converted image, in the annotation file's
  order: ``file_name``, ``image_id``, the sampled ``params`` and the
  ``sha256`` of the written file;
* ``failures.jsonl``: one line per image that could not be converted
  (missing, empty, truncated or undecodable), with the reason;
* ``.coco_to_night/``: the run's journal, one line per image written as soon
  as the image is, which ``resume`` and ``merge`` read.

With the ``isp`` backend an image's result depends only on ``(seed, image
id)``, so outputs are byte-identical across ``workers``, ``shard`` and a
``kill -9`` followed by ``resume=True``. The shards, the journal, the run's
signature and the clean-up of a killed run's temporaries are the package's
one resumable-job machinery (:mod:`lowlight_mm.jobs`), which
``extract_poses.py`` runs on too.
"""
import dataclasses
import glob
import json
import multiprocessing as mp
import os
import os.path as osp
import sys
import time
from typing import List, Tuple

from ..fileio import check_output_location, file_sha256
from .. import jobs
from ..compat import opencv_fork_safe
from ..utils.cli import InputError
from ..utils.json_files import read_json
from ..jobs import read_journal
from . import isp, twin
from .night_backends import backend_settings, build_backend

__all__ = ['convert_coco_to_night', 'ConversionResult', 'NightConversionError',
           'load_coco', 'select_images', 'build_output_annotations', 'parse_ranges',
           'journal_path', 'read_journal', 'STATE_DIR', 'PERSON_CATEGORY_ID']

STATE_DIR = '.coco_to_night'
PERSON_CATEGORY_ID = 1


class NightConversionError(InputError):
    """Bad input to the conversion; the message names the file and record."""


@dataclasses.dataclass
class ConversionResult:
    """What a call of :func:`convert_coco_to_night` did.

    Attributes:
        shard (tuple[int, int]): (I, N) of this run.
        processed (int): images converted (or failed) in this call.
        skipped (int): images a previous run had finished (``resume``).
        failed (list[dict]): journal records (``file_name``, ``image_id``,
            ``reason``) of the failed images: of the whole dataset once the
            final files are written, else of this shard.
        n_ok (int): images converted, over the same scope as ``failed``.
        seconds (float): wall time of the conversion loop.
        finalised (bool): whether the annotation file, manifest and failure
            list were written (a single shard or a merge); False for one
            shard of several.
    """

    shard: Tuple[int, int]
    processed: int
    skipped: int
    failed: List[dict]
    n_ok: int
    seconds: float
    finalised: bool

    @property
    def complete(self) -> bool:
        """True when no image failed."""
        return not self.failed


# ---------------------------------------------------------------------------
# Input checks and selection.
# ---------------------------------------------------------------------------
def load_coco(path):
    """Load and check a COCO annotation file.

    Raises:
        NightConversionError: missing file, invalid JSON, or a malformed
            image or annotation record.
    """
    data = read_json(path, NightConversionError, missing='annotation file not found')
    if not isinstance(data, dict) or not isinstance(data.get('images'), list):
        raise NightConversionError(f'{path}: expected a COCO dict with an "images" list')
    seen = set()
    for i, img in enumerate(data['images']):
        if not (isinstance(img, dict) and 'id' in img
                and isinstance(img.get('file_name'), str)):
            raise NightConversionError(f'{path}: images[{i}] must have "id" and a '
                                       f'string "file_name"; got {img!r:.200}')
        if img['id'] in seen:
            raise NightConversionError(f'{path}: images[{i}] repeats image id '
                                       f'{img["id"]!r}')
        if osp.isabs(img['file_name']) or '..' in img['file_name'].split('/'):
            raise NightConversionError(f'{path}: images[{i}] file_name '
                                       f'{img["file_name"]!r} must be a relative path '
                                       'inside the image directory')
        seen.add(img['id'])
    anns = data.get('annotations', [])
    if not isinstance(anns, list):
        raise NightConversionError(f'{path}: "annotations" must be a list')
    for i, ann in enumerate(anns):
        if not (isinstance(ann, dict) and 'image_id' in ann):
            raise NightConversionError(f'{path}: annotations[{i}] has no "image_id"')
    return data


def select_images(data, person_only=False, limit=None):
    """The images to convert, in file order.

    Args:
        data (dict): COCO annotations.
        person_only (bool): keep only images with a person annotation.
        limit (int, optional): keep the first ``limit``.

    Returns:
        list[dict]: image records.
    """
    images = data['images']
    if person_only:
        with_person = {a['image_id'] for a in data.get('annotations', [])
                       if a.get('category_id') == PERSON_CATEGORY_ID}
        images = [im for im in images if im['id'] in with_person]
    if limit is not None:
        images = images[:limit]
    return images


def parse_ranges(text):
    """ISP range overrides from JSON text (``coco_to_night.py --ranges``).

    Args:
        text (str | None): a JSON object, e.g. ``'{"darkness_range": [0.02, 0.2]}'``;
            None or empty: no overrides.

    Returns:
        dict: the overrides (their keys and values are checked when the ISP
        backend is built).

    Raises:
        NightConversionError: not JSON, or not an object.
    """
    try:
        over = json.loads(text) if text else {}
    except json.JSONDecodeError as e:
        raise NightConversionError(f'--ranges is not valid JSON ({e})') from None
    if not isinstance(over, dict):
        raise NightConversionError('--ranges must be a JSON object')
    return over


def build_output_annotations(data, ok_ids, person_only, info):
    """The input annotations restricted to ``ok_ids``, plus the info entry."""
    out = dict(data)
    out['info'] = dict(data.get('info') or {}, night_synthesis=info)
    out['images'] = [im for im in data['images'] if im['id'] in ok_ids]
    anns = [a for a in data.get('annotations', []) if a['image_id'] in ok_ids]
    if person_only:
        anns = [a for a in anns if a.get('category_id') == PERSON_CATEGORY_ID]
        if 'categories' in data:
            out['categories'] = [c for c in data['categories']
                                 if c.get('id') == PERSON_CATEGORY_ID]
    if 'annotations' in data or anns:
        out['annotations'] = anns
    return out


# ---------------------------------------------------------------------------
# Journal.
# ---------------------------------------------------------------------------
def state_dir(out_img_dir):
    return osp.join(out_img_dir, STATE_DIR)


def journal_path(out_img_dir, shard):
    """The journal of shard ``(I, N)``."""
    return osp.join(state_dir(out_img_dir), f'journal-{shard[0]}-of-{shard[1]}.jsonl')


def _jsonable(obj):
    return json.loads(json.dumps(obj))


# ---------------------------------------------------------------------------
# The conversion.
# ---------------------------------------------------------------------------
def convert_coco_to_night(ann, img_dir, out_ann, out_img_dir, backend='isp',
                          backend_cfg=None, *, seed=0, workers=1,
                          shard=(0, 1), merge=False, resume=False,
                          jpeg_quality=95, person_only=False, limit=None,
                          progress=True, log=print, sleep_per_image=0.0,
                          calibrate_to=None, calibrate_frames=20, calibrate_seeds=1):
    """Convert a COCO-format dataset to its night twin (see the module doc).

    Args:
        ann (str): input COCO annotation file.
        img_dir (str): input image directory.
        out_ann (str): output annotation file (must differ from ``ann``).
        out_img_dir (str): output image directory (must differ from
            ``img_dir``); also gets ``manifest.jsonl``, ``failures.jsonl``
            and the journal.
        backend (str | NightBackend): ``'isp'``, ``'cyclegan_turbo'`` or a
            ready backend (see :mod:`.backends`).
        backend_cfg (dict, optional): the backend's arguments when
            ``backend`` is a name: ``preset``, ``ranges`` for the ISP;
            ``repo``, ``sd_turbo``, ``checkpoint``, ``device``, ``fp16``,
            ``batch_size`` for CycleGAN-Turbo.
        seed (int): global seed.
        workers (int): worker processes (backends with ``parallel``).
        shard (tuple[int, int]): convert only images ``i`` with
            ``i % N == I``.
        merge (bool): combine finished shards into the final files (no
            conversion; the backend is not built).
        resume (bool): skip images an earlier run with the same settings
            finished.
        jpeg_quality (int): for JPEG outputs, in [1, 100].
        person_only (bool): only images with a person annotation.
        limit (int, optional): only the first ``limit`` selected images.
        progress (bool): a progress bar on stderr.
        log (callable | None): called with each summary line.
        sleep_per_image (float): slows each image down (interruption tests).
        calibrate_to (str | dict, optional): ``isp`` only: a stats JSON
            (``tools/analysis/image_stats.py``), footage or an
            :data:`.isp.ARID_STATS` name, which the ISP ranges are first
            fitted to (:func:`_calibrate`; recorded in the annotation's
            ``info['night_synthesis']['calibration']`` and calibration.json).
        calibrate_frames (int): source images of the fit.
        calibrate_seeds (int): fit the twins of seeds ``seed`` to
            ``seed + calibrate_seeds - 1``, pooled (the twins written are
            still ``seed``'s): for ranges meant for any seed, such as a
            preset. 1, the default, fits the very twins this run writes.

    Returns:
        ConversionResult

    Raises:
        NightConversionError: bad arguments or input files (nothing new is
            written), or a resume/merge that does not match the earlier run.
        InputError: the backend cannot be built (e.g. a missing
            CycleGAN-Turbo checkout).
    """
    log = log or (lambda line: None)
    shard, data = _check_call(ann, img_dir, out_ann, out_img_dir, workers, limit,
                              jpeg_quality, shard)
    images = select_images(data, person_only, limit)
    built, sig = _calibrated_backend(
        backend, backend_cfg, merge, images, log, ann=ann, img_dir=img_dir, seed=seed,
        jpeg_quality=jpeg_quality, person_only=person_only, limit=limit,
        calibrate=(calibrate_to, calibrate_frames, calibrate_seeds))
    os.makedirs(state_dir(out_img_dir), exist_ok=True)
    ctx = dict(data=data, images=images, sig=sig, out_ann=out_ann,
               out_img_dir=out_img_dir, person_only=person_only, log=log,
               ann=ann)
    wcfg = dict(img_dir=img_dir, out_img_dir=out_img_dir, backend=built,
                jpeg_quality=jpeg_quality, sleep=sleep_per_image)
    return _convert_or_merge(ctx, merge, shard, resume, wcfg, workers, progress)


def _calibrated_backend(backend, backend_cfg, merge, images, log, *, ann, img_dir,
                        seed, jpeg_quality, person_only, limit, calibrate):
    """The backend, its ISP ranges first fitted where ``calibrate``'s target
    (``(calibrate_to, calibrate_frames, calibrate_seeds)``) is set, and the
    run's signature (:func:`_backend_and_signature`)."""
    target, frames, seeds = calibrate
    cfg, calibration = dict(backend_cfg or {}), None
    if target is not None:
        cfg, calibration = _calibrate(backend, cfg, target, images, img_dir,
                                      seed, frames, log, seeds)
    return _backend_and_signature(backend, cfg, merge, calibration, ann=ann,
                                  img_dir=img_dir, seed=seed,
                                  jpeg_quality=jpeg_quality,
                                  person_only=person_only, limit=limit)


def _convert_or_merge(ctx, merge, shard, resume, wcfg, workers, progress):
    """The run's work once checked and built: a merge of finished shards, or
    one shard's conversion (:func:`_run_shard`), followed by the final files
    where it is the only shard."""
    if merge:
        return _finalise(ctx, merge=True, result=ConversionResult(
            shard, 0, 0, [], 0, 0.0, False))
    log = ctx['log']
    result = _run_shard(ctx['images'], shard, ctx['sig'], resume, wcfg, workers,
                        progress, log)
    if shard[1] > 1:
        log('run again with --merge (merge=True) once every shard is done')
        return result
    return _finalise(ctx, merge=False, result=result)


def _run_shard(images, shard, sig, resume, wcfg, workers, progress, log):
    """Convert shard ``(I, N)``'s images that are not already done, journalled
    (resume checked against the interrupted run), and log one summary line.

    Returns:
        ConversionResult: the shard's, from its journal.
    """
    out_img_dir = wcfg['out_img_dir']
    mine = jobs.select_shard(images, *shard)
    journal = jobs.Journal(journal_path(out_img_dir, shard))
    done = _start_shard(journal, sig, resume, out_img_dir)
    todo = _pending(mine, done, out_img_dir)
    t0 = time.perf_counter()
    n_fail = _convert(todo, journal, wcfg, workers, progress)
    dt = time.perf_counter() - t0
    result = _shard_result(journal, mine, shard, len(todo), dt)
    rate = len(todo) / dt if dt > 0 and todo else 0.0
    log(f'shard {shard[0]}/{shard[1]}: {len(todo)} processed in {dt:.1f} s '
        f'({rate:.1f} img/s), {result.skipped} already done, {n_fail} failed in '
        'this run')
    return result


def _check_call(ann, img_dir, out_ann, out_img_dir, workers, limit, jpeg_quality, shard):
    """Refuse impossible arguments and bad inputs before anything is written.

    Returns:
        tuple: the shard ``(I, N)`` and the checked annotations (:func:`load_coco`).
    """
    if workers < 1:
        raise NightConversionError(f'workers must be >= 1, got {workers}')
    if limit is not None and limit < 1:
        raise NightConversionError(f'limit must be >= 1, got {limit}')
    if not 1 <= jpeg_quality <= 100:
        raise NightConversionError(f'jpeg_quality must be in [1, 100], got {jpeg_quality}')
    shard = jobs.check_shard(shard, NightConversionError, option='shard')
    data = load_coco(ann)
    if not osp.isdir(img_dir):
        raise NightConversionError(f'{img_dir}: image directory not found')
    if osp.abspath(img_dir) == osp.abspath(out_img_dir):
        raise NightConversionError('the output image directory must differ from '
                                   f'the input one ({img_dir})')
    if osp.abspath(out_ann) == osp.abspath(ann):
        raise NightConversionError(f'{out_ann}: the output annotation file must '
                                   'differ from the input (which stays untouched)')
    # both outputs writable before the first image is converted, so a long run
    # does not fail at its end on a location it could have refused at once
    check_output_location(out_ann, 'output annotation file', error=NightConversionError)
    check_output_location(out_img_dir, 'output image directory', folder=True,
                          error=NightConversionError)
    return shard, data


def _backend_and_signature(backend, cfg, merge, calibration, **run):
    """The backend (None when merging: a GPU model is not loaded for that) and
    the run's signature, which resume and merge compare."""
    if isinstance(backend, str):
        name = backend
        if merge:
            settings, built = backend_settings(name, seed=run['seed'], **cfg), None
        else:
            built = build_backend(name, seed=run['seed'], **cfg)
            settings = built.settings()
    else:
        built, name, settings = backend, backend.name, backend.settings()
    sig = _jsonable(dict(
        ann=osp.abspath(run['ann']), img_dir=osp.abspath(run['img_dir']), backend=name,
        seed=run['seed'], jpeg_quality=run['jpeg_quality'],
        person_only=run['person_only'], limit=run['limit'], backend_settings=settings))
    if calibration is not None:
        sig['calibration'] = _jsonable(calibration)
    return built, sig


def _run_path(journal_file):
    """The signature file beside a shard's journal."""
    return journal_file[:-len('.jsonl')] + '.run.json'


def _start_shard(journal, sig, resume, out_img_dir):
    """Check a resume against the interrupted run, record this run's signature,
    clean a killed run's temporaries; returns the journal's records."""
    sig_path = _run_path(journal.path)
    done = {}
    if resume and osp.isfile(sig_path):
        old = jobs.load_record(sig_path)
        if old != sig:
            key = jobs.first_difference(old or {}, sig) or 'signature'
            raise NightConversionError(
                f'{sig_path}: resume with different settings ({key}) than the '
                'interrupted run; rerun without resume or with the same '
                'arguments')
        done = journal.read()
    elif not resume:
        journal.reset()
    twin.atomic_write_text(sig_path, json.dumps(sig, sort_keys=True))
    if 'calibration' in sig:
        twin.atomic_write_text(osp.join(out_img_dir, 'calibration.json'),
                               json.dumps(sig['calibration'], indent=1, sort_keys=True))
    # Left by a killed run: only our own prefix, and only files whose writer is
    # dead; a concurrent shard's in-flight temporary stays.
    jobs.open_work_dir(out_img_dir, twin.TMP_PREFIX)
    return done


def _pending(mine, done, out_img_dir):
    """The images of ``mine`` without a finished record whose file is intact."""
    todo = []
    for im in mine:
        r = done.get(json.dumps(im['id']))
        if r is not None and r.get('status') == 'ok':
            out = osp.join(out_img_dir, im['file_name'])
            if osp.isfile(out) and file_sha256(out) == r['sha256']:
                continue
        todo.append(im)
    return todo


def _shard_result(journal, mine, shard, processed, seconds):
    """The shard's :class:`ConversionResult`, from its journal."""
    recs = journal.read()
    mine_recs = [recs.get(json.dumps(im['id']), dict(
        image_id=im['id'], file_name=im['file_name'], status='failed',
        reason='not converted')) for im in mine]
    failed = [r for r in mine_recs if r.get('status') != 'ok']
    return ConversionResult(shard, processed, len(mine) - processed, failed,
                            len(mine) - len(failed), seconds, False)


def _target_name(target):
    return target if isinstance(target, str) else 'the given stats'


def _warn_if_missed(res, target):
    """One line on stderr when the fit missed a tolerance (it was only in calibration.json)."""
    from .calibrate import TOLERANCES
    missed = [k for k, ok in (res.get('within') or {}).items() if ok is False]
    if not missed:
        return
    err = res['errors']
    worst = {'mean': max(abs(v) for v in err['mean']), 'std': max(abs(v) for v in err['std']),
             'noise': err.get('noise_max')}
    parts = [f'{k} off by {worst[k]:.0%} (tolerance {TOLERANCES[k]:.0%})' for k in missed]
    print(f'warning: calibration to {_target_name(target)} missed its tolerance: '
          f'{", ".join(parts)}; the twins follow the fit anyway (see calibration.json)',
          file=sys.stderr, flush=True)


def _calibrate(backend, cfg, target, images, img_dir, seed, n_frames, log, n_seeds=1):
    """Fit the ISP ranges to ``target`` on the first ``n_frames`` images.

    ``target``: a stats JSON (``tools/analysis/image_stats.py``), footage (a
    folder, video or video list) or an :data:`.isp.ARID_STATS` name; the fit
    is :func:`.calibrate.calibrate` on the first ``n_frames`` selected
    images, whose twins' statistics it matches to the target's.

    Returns:
        tuple[dict, dict]: the backend config with the fitted ranges, and
        the fit's record (target, fitted ranges, errors; no wall time).
    """
    from . import calibrate as cal
    if backend != 'isp':
        raise NightConversionError(f'calibrate_to needs the isp backend, got {backend!r}')
    if n_frames < 1:
        raise NightConversionError(f'calibrate_frames must be >= 1, got {n_frames}')
    if n_seeds < 1:
        raise NightConversionError(f'calibrate_seeds must be >= 1, got {n_seeds}')
    frames, keys = [], []
    for im in images[:n_frames]:
        img, why = twin.read_image(osp.join(img_dir, im['file_name']))
        if img is not None:
            frames.append(img[..., ::-1])  # the fit works in RGB
            keys.append(im['id'])  # the fit sees the twins it will write
    if not frames:
        raise NightConversionError(f'{img_dir}: no decodable image to calibrate on')
    preset = cfg.get('preset', 'arid')
    try:
        res = cal.calibrate(target, frames, preset=preset, ranges=cfg.get('ranges'),
                            seed=seed, keys=keys, log=log,
                            seeds=range(seed, seed + n_seeds))
    except ValueError as e:  # a bad range in the preset or overrides
        raise NightConversionError(f'calibration to {_target_name(target)}: {e}') from None
    _warn_if_missed(res, target)
    log(f'calibrated to {target if isinstance(target, str) else "stats"} in '
        f'{res["seconds"]} s: mean err {[round(v, 3) for v in res["errors"]["mean"]]}, '
        f'std err {[round(v, 3) for v in res["errors"]["std"]]}')
    # Without the fit's wall time: the record joins the run's signature,
    # which --resume compares.
    record = {k: v for k, v in res.items() if k != 'seconds'}
    record['target_source'] = target if isinstance(target, str) else 'dict'
    cfg = dict(cfg, preset=preset, ranges=dict(cfg.get('ranges') or {}, **res['ranges']))
    return cfg, record


def _convert(todo, journal, wcfg, workers, progress):
    """Convert ``todo``, appending one journal line per image; returns #failed."""
    n_fail = 0
    backend = wcfg['backend']
    bar = jobs.progress_bar(len(todo), 'img', 'coco_to_night', progress, file=sys.stderr)
    with journal.appending() as write:
        def record(r):
            nonlocal n_fail
            n_fail += r['status'] != 'ok'
            write(r)
            if bar is not None:
                bar.update(1)

        tasks = [(im['id'], im['file_name']) for im in todo]
        if backend.batch_size > 1:
            _convert_batched(tasks, wcfg, record)
        elif workers == 1 or len(tasks) <= 1 or not backend.parallel:
            # In this process: not init_worker, whose one-thread cap on
            # OpenCV would outlive the call.
            with twin.in_process_worker(wcfg):
                for t in tasks:
                    record(twin.convert_one(t))
        else:
            if backend.name == 'isp':  # one noise pool for all the workers
                isp.build_noise_pool()
            pool_ctx = mp.get_context('fork')
            with opencv_fork_safe(), \
                    pool_ctx.Pool(workers, twin.init_worker, (wcfg, )) as pool:
                for r in pool.imap_unordered(twin.convert_one, tasks, chunksize=4):
                    record(r)
    if bar is not None:
        bar.close()
    return n_fail


def _convert_batched(tasks, wcfg, record):
    """Batches of ``backend.batch_size`` decodable images, in this process."""
    backend = wcfg['backend']
    bs = backend.batch_size
    for start in range(0, len(tasks), bs):
        batch, imgs = [], []
        for image_id, file_name in tasks[start:start + bs]:
            rec = dict(image_id=image_id, file_name=file_name)
            img, why = twin.read_image(osp.join(wcfg['img_dir'], file_name))
            if img is None:
                record(dict(rec, status='failed', reason=why))
            else:
                batch.append(rec)
                imgs.append(img)
        if not imgs:
            continue
        outs = backend.batch(imgs, [r['image_id'] for r in batch])
        for rec, (out, params) in zip(batch, outs):
            record(twin.write_one(rec, out, params, wcfg))


def _finalise(ctx, merge, result):
    """Write the annotation file, manifest and failure list from the journals."""
    out_img_dir, sig, log = ctx['out_img_dir'], ctx['sig'], ctx['log']
    sdir = state_dir(out_img_dir)
    if merge:
        runs = sorted(glob.glob(osp.join(glob.escape(sdir), 'journal-*-of-*.run.json')))
        if not runs:
            raise NightConversionError(f'{sdir}: no shard journals to merge')
        counts = {int(osp.basename(p).split('-of-')[1].split('.')[0])
                  for p in runs}
        if len(counts) != 1:
            raise NightConversionError(f'{sdir}: journals from different shard '
                                       f'counts {sorted(counts)}; remove the stale ones')
        n = counts.pop()
    else:
        n = 1
    recs = {}
    for i in range(n):
        jp = journal_path(out_img_dir, (i, n))
        sp = _run_path(jp)
        if not osp.isfile(sp):
            raise NightConversionError(f'{sp}: shard {i}/{n} has not been run')
        other = jobs.load_record(sp)
        if other != sig:
            key = jobs.first_difference(other or {}, sig) or 'signature'
            raise NightConversionError(f'{sp}: shard {i}/{n} ran with different '
                                       f'settings ({key}) than these arguments')
        recs.update(read_journal(jp))
    images = ctx['images']
    missing = [im for im in images if json.dumps(im['id']) not in recs]
    if missing:
        raise NightConversionError(
            f'{len(missing)} image(s) not converted yet (first: '
            f'{missing[0]["file_name"]}); finish the shards with resume')
    ok, failed = [], []
    for im in images:
        r = recs[json.dumps(im['id'])]
        (ok if r['status'] == 'ok' else failed).append(r)
    from lowlight_mm import __version__
    settings = sig['backend_settings']
    info = dict(backend=sig['backend'], version=__version__, seed=sig['seed'],
                jpeg_quality=sig['jpeg_quality'], source=osp.basename(ctx['ann']),
                backend_settings=settings)
    if 'calibration' in sig:  # the fit that set the ranges (reproducible)
        info['calibration'] = sig['calibration']
    # The ISP's preset and ranges at the top level too, where readers of
    # earlier files look for them.
    info.update({k: settings[k] for k in ('preset', 'ranges') if k in settings})
    out = build_output_annotations(ctx['data'], {r['image_id'] for r in ok},
                                   ctx['person_only'], info)
    twin.atomic_write_text(ctx['out_ann'], json.dumps(out))
    man = ''.join(json.dumps(dict(file_name=r['file_name'],
                                  image_id=r['image_id'], params=r['params'],
                                  sha256=r['sha256']), sort_keys=True) + '\n'
                  for r in ok)
    twin.atomic_write_text(osp.join(out_img_dir, 'manifest.jsonl'), man)
    fails = ''.join(json.dumps(dict(file_name=r['file_name'],
                                    image_id=r['image_id'],
                                    reason=r['reason']), sort_keys=True) + '\n'
                    for r in failed)
    twin.atomic_write_text(osp.join(out_img_dir, 'failures.jsonl'), fails)
    log(f'{len(ok)} image(s) converted, {len(failed)} failed; wrote {ctx["out_ann"]}')
    for r in failed[:10]:
        log(f'failed: {r["file_name"]}: {r["reason"]}')
    if len(failed) > 10:
        log(f'... {len(failed) - 10} more in failures.jsonl')
    return dataclasses.replace(result, failed=failed, n_ok=len(ok), finalised=True)
