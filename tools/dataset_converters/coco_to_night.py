"""Make a low-light twin of a COCO-format dataset, image by image.

Every output image has the file name and the size of its input, so the
annotations carry over unchanged. The output annotation file is the input's,
with one addition (``info['night_synthesis']``: backend, version, seed,
ranges) and without the images that failed (and their annotations).

Next to the output images:

* ``manifest.jsonl``: one line per converted image, in the annotation file's
  order: ``file_name``, ``image_id``, the sampled ``params`` and the
  ``sha256`` of the written file;
* ``failures.jsonl``: one line per image that could not be converted
  (missing, empty, truncated or undecodable), with the reason;
* ``.coco_to_night/``: the run's journal, which ``--resume`` and ``--merge``
  read.

With the ``isp`` backend an image's result depends only on ``(--seed, image
id)``, so outputs are byte-identical across ``--workers``, ``--shard`` and a
``kill -9`` followed by ``--resume``.

Examples::

    python tools/dataset_converters/coco_to_night.py \\
        --ann data/coco/annotations/person_keypoints_train2017.json \\
        --img-dir data/coco/train2017 --out-img-dir data/coco/train2017_night \\
        --out-ann data/coco/annotations/person_keypoints_train2017_night.json \\
        --workers 8 --seed 0

    # two machines, then merge:
    ... --shard 0/2   and   ... --shard 1/2   then   ... --merge

Exit status: 0 on success, 2 on bad arguments or input files, 3 when some
images failed (the rest were converted and listed).
"""
import argparse
import glob
import json
import multiprocessing as mp
import os
import os.path as osp
import sys
import time

from lowlight_mm.lowlight.twin import (TMP_PREFIX, atomic_write_bytes,
                                       atomic_write_text, convert_one_isp,
                                       encode_image, init_worker, read_image,
                                       sha256_bytes, sha256_file)

EXIT_OK, EXIT_USAGE, EXIT_FAILED = 0, 2, 3
STATE_DIR = '.coco_to_night'
PERSON_CATEGORY_ID = 1


class InputError(Exception):
    """Bad input: the message names the file, the record and what was expected."""


# ---------------------------------------------------------------------------
# Small, pure helpers.
# ---------------------------------------------------------------------------
def parse_shard(text):
    """'I/N' (0-based I) -> (I, N)."""
    try:
        i, n = (int(v) for v in text.split('/'))
    except (ValueError, AttributeError):
        raise argparse.ArgumentTypeError(
            f'--shard must be I/N with integers, e.g. 0/4; got {text!r}')
    if n < 1 or not 0 <= i < n:
        raise argparse.ArgumentTypeError(
            f'--shard I/N needs N >= 1 and 0 <= I < N; got {text!r}')
    return i, n


def load_coco(path):
    """Load and check a COCO annotation file.

    Raises:
        InputError: missing file, invalid JSON, or a malformed image record.
    """
    if not osp.isfile(path):
        raise InputError(f'{path}: annotation file not found')
    try:
        with open(path) as f:
            data = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f'{path}: not valid JSON ({e})')
    if not isinstance(data, dict) or not isinstance(data.get('images'), list):
        raise InputError(f'{path}: expected a COCO dict with an "images" list')
    seen = set()
    for i, img in enumerate(data['images']):
        if not (isinstance(img, dict) and 'id' in img
                and isinstance(img.get('file_name'), str)):
            raise InputError(f'{path}: images[{i}] must have "id" and a '
                             f'string "file_name"; got {img!r:.200}')
        if img['id'] in seen:
            raise InputError(f'{path}: images[{i}] repeats image id '
                             f'{img["id"]!r}')
        if osp.isabs(img['file_name']) or '..' in img['file_name'].split('/'):
            raise InputError(f'{path}: images[{i}] file_name '
                             f'{img["file_name"]!r} must be a relative path '
                             'inside --img-dir')
        seen.add(img['id'])
    anns = data.get('annotations', [])
    if not isinstance(anns, list):
        raise InputError(f'{path}: "annotations" must be a list')
    for i, ann in enumerate(anns):
        if not (isinstance(ann, dict) and 'image_id' in ann):
            raise InputError(f'{path}: annotations[{i}] has no "image_id"')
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
# Journal and state.
# ---------------------------------------------------------------------------
def state_dir(out_img_dir):
    return osp.join(out_img_dir, STATE_DIR)


def journal_path(out_img_dir, shard):
    return osp.join(state_dir(out_img_dir), f'journal-{shard[0]}-of-{shard[1]}.jsonl')


def read_journal(path):
    """Records from a journal; a torn last line (kill -9) is ignored."""
    recs = {}
    if not osp.isfile(path):
        return recs
    with open(path, 'rb') as f:
        for line in f:
            try:
                r = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                continue
            if isinstance(r, dict) and 'image_id' in r:
                recs[json.dumps(r['image_id'])] = r
    return recs


def run_signature(args, ranges, backend_desc):
    """What must match for ``--resume`` and ``--merge`` to reuse results."""
    return dict(ann=osp.abspath(args.ann), img_dir=osp.abspath(args.img_dir),
                backend=args.backend, seed=args.seed, preset=args.preset,
                ranges=ranges, jpeg_quality=args.jpeg_quality,
                person_only=args.person_only, limit=args.limit,
                backend_settings=backend_desc)


def _jsonable(obj):
    return json.loads(json.dumps(obj))


# ---------------------------------------------------------------------------
# CLI.
# ---------------------------------------------------------------------------
def build_parser():
    p = argparse.ArgumentParser(
        description='Synthesise a low-light twin of a COCO-format dataset '
        '(same file names, sizes and annotations).')
    p.add_argument('--ann', required=True, help='input COCO annotation file')
    p.add_argument('--img-dir', required=True, help='input image directory')
    p.add_argument('--out-img-dir', required=True,
                   help='output image directory (also gets manifest.jsonl, '
                   'failures.jsonl)')
    p.add_argument('--out-ann', required=True, help='output annotation file')
    p.add_argument('--backend', choices=('isp', 'cyclegan_turbo'),
                   default='isp', help='physics ISP (CPU) or CycleGAN-Turbo '
                   '(GPU, local weights)')
    p.add_argument('--workers', type=int, default=1,
                   help='worker processes for the isp backend')
    p.add_argument('--seed', type=int, default=0, help='global seed')
    p.add_argument('--preset', default='default',
                   help='isp darkness preset: default, mild, dark, extreme')
    p.add_argument('--ranges', default=None,
                   help='JSON dict overriding isp ranges, e.g. '
                   '\'{"darkness_range": [0.02, 0.2]}\'')
    p.add_argument('--shard', type=parse_shard, default=(0, 1),
                   help='convert only shard I of N (0-based), e.g. 0/4')
    p.add_argument('--merge', action='store_true',
                   help='combine finished shards into the final annotation '
                   'file, manifest and failure list')
    p.add_argument('--resume', action='store_true',
                   help='skip images finished by an earlier run')
    p.add_argument('--jpeg-quality', type=int, default=95)
    p.add_argument('--person-only', action='store_true',
                   help='only images with a person annotation (category 1)')
    p.add_argument('--limit', type=int, default=None,
                   help='only the first N selected images')
    g = p.add_argument_group('cyclegan_turbo backend')
    g.add_argument('--cyclegan-repo', help='img2img-turbo checkout')
    g.add_argument('--sd-turbo', help='local stabilityai/sd-turbo snapshot')
    g.add_argument('--cyclegan-ckpt', help='day2night.pkl')
    g.add_argument('--device', default='cuda')
    g.add_argument('--fp16', action='store_true')
    g.add_argument('--batch-size', type=int, default=4)
    p.add_argument('--no-progress', action='store_true',
                   help='no progress bar')
    # Slows each image down; used by the interruption test only.
    p.add_argument('--sleep-per-image', type=float, default=0.0,
                   help=argparse.SUPPRESS)
    return p


def _fail(msg):
    print(f'coco_to_night: error: {msg}', file=sys.stderr)
    return EXIT_USAGE


def main(argv=None):
    """Run the converter; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except InputError as e:
        return _fail(str(e))


def _resolve_ranges(args):
    from lowlight_mm.lowlight import isp
    try:
        over = json.loads(args.ranges) if args.ranges else {}
    except json.JSONDecodeError as e:
        raise InputError(f'--ranges is not valid JSON ({e})')
    if not isinstance(over, dict):
        raise InputError('--ranges must be a JSON object')
    try:
        return _jsonable(isp.resolve_ranges(args.preset, **over))
    except ValueError as e:
        raise InputError(f'--ranges/--preset: {e}')


def _run(args):
    if args.workers < 1:
        raise InputError(f'--workers must be >= 1, got {args.workers}')
    if args.limit is not None and args.limit < 1:
        raise InputError(f'--limit must be >= 1, got {args.limit}')
    if not 1 <= args.jpeg_quality <= 100:
        raise InputError(f'--jpeg-quality must be in [1, 100], got '
                         f'{args.jpeg_quality}')
    data = load_coco(args.ann)
    if not osp.isdir(args.img_dir):
        raise InputError(f'{args.img_dir}: image directory not found')
    if osp.abspath(args.img_dir) == osp.abspath(args.out_img_dir):
        raise InputError('--out-img-dir must differ from --img-dir')
    if osp.abspath(args.out_ann) == osp.abspath(args.ann):
        raise InputError('--out-ann must differ from --ann (the input stays '
                         'untouched)')
    ranges = _resolve_ranges(args)
    images = select_images(data, args.person_only, args.limit)

    translator = None
    if args.backend == 'cyclegan_turbo' and not args.merge:
        from lowlight_mm.lowlight.cyclegan_turbo import (
            CycleGANTurboTranslator, MissingCycleGANTurboError)
        try:
            translator = CycleGANTurboTranslator(
                repo=args.cyclegan_repo, sd_turbo=args.sd_turbo,
                checkpoint=args.cyclegan_ckpt, device=args.device,
                fp16=args.fp16, batch_size=args.batch_size, seed=args.seed,
                channel_order='bgr')
        except MissingCycleGANTurboError as e:
            raise InputError(str(e))
        backend_desc = translator.describe()
    elif args.backend == 'cyclegan_turbo':
        backend_desc = dict(backend='cyclegan_turbo')
    else:
        backend_desc = dict(backend='isp', preset=args.preset)
    sig = _jsonable(run_signature(args, ranges, backend_desc))

    os.makedirs(state_dir(args.out_img_dir), exist_ok=True)
    if args.merge:
        return _finalise(args, data, images, sig, ranges, merge=True)

    shard = args.shard
    mine = [im for i, im in enumerate(images) if i % shard[1] == shard[0]]
    jpath = journal_path(args.out_img_dir, shard)
    sig_path = jpath[:-len('.jsonl')] + '.run.json'
    done = {}
    if args.resume and osp.isfile(sig_path):
        with open(sig_path) as f:
            old = json.load(f)
        if old != sig:
            raise InputError(f'{sig_path}: --resume with different settings '
                             'than the interrupted run; rerun without '
                             '--resume or with the same arguments')
        done = read_journal(jpath)
    elif not args.resume and osp.isfile(jpath):
        os.remove(jpath)
    atomic_write_text(sig_path, json.dumps(sig, sort_keys=True))
    _clean_temp_files(args.out_img_dir)

    todo = []
    for im in mine:
        r = done.get(json.dumps(im['id']))
        if r is not None and r.get('status') == 'ok':
            out = osp.join(args.out_img_dir, im['file_name'])
            if osp.isfile(out) and sha256_file(out) == r['sha256']:
                continue
        todo.append(im)
    skipped = len(mine) - len(todo)

    t0 = time.perf_counter()
    n_fail = _convert(args, todo, jpath, ranges, translator)
    dt = time.perf_counter() - t0
    rate = len(todo) / dt if dt > 0 and todo else 0.0
    print(f'coco_to_night: shard {shard[0]}/{shard[1]}: {len(todo)} processed '
          f'in {dt:.1f} s ({rate:.1f} img/s), {skipped} already done, '
          f'{n_fail} failed in this run')
    if shard[1] > 1:
        print('coco_to_night: run again with --merge once every shard is done')
        recs = read_journal(jpath)
        bad = sum(1 for im in mine
                  if recs.get(json.dumps(im['id']), {}).get('status') != 'ok')
        return EXIT_FAILED if bad else EXIT_OK
    return _finalise(args, data, images, sig, ranges, merge=False)


def _clean_temp_files(out_img_dir):
    # Left by a killed run; only our own prefix is touched.
    for path in glob.glob(osp.join(glob.escape(out_img_dir), '**',
                                   TMP_PREFIX + '*'), recursive=True):
        try:
            os.remove(path)
        except OSError:
            pass


def _progress(total, disable):
    from tqdm import tqdm
    return tqdm(total=total, unit='img', disable=disable, file=sys.stderr,
                desc='coco_to_night')


def _convert(args, todo, jpath, ranges, translator):
    """Convert ``todo``, appending one journal line per image; returns #failed."""
    n_fail = 0
    bar = _progress(len(todo), args.no_progress)
    with open(jpath, 'a') as journal:
        def record(r):
            nonlocal n_fail
            n_fail += r['status'] != 'ok'
            # The line goes to the OS at once: a kill -9 cannot lose it.
            journal.write(json.dumps(r, sort_keys=True) + '\n')
            journal.flush()
            bar.update(1)

        if translator is not None:
            _convert_cyclegan(args, todo, translator, record)
        else:
            cfg = dict(img_dir=args.img_dir, out_img_dir=args.out_img_dir,
                       seed=args.seed, preset=args.preset,
                       ranges={k: v for k, v in ranges.items()},
                       jpeg_quality=args.jpeg_quality,
                       sleep=args.sleep_per_image)
            tasks = [(im['id'], im['file_name']) for im in todo]
            if args.workers == 1 or len(tasks) <= 1:
                init_worker(cfg)
                for t in tasks:
                    record(convert_one_isp(t))
            else:
                ctx = mp.get_context('fork')
                with ctx.Pool(args.workers, init_worker, (cfg, )) as pool:
                    for r in pool.imap_unordered(convert_one_isp, tasks,
                                                 chunksize=4):
                        record(r)
    bar.close()
    return n_fail


def _convert_cyclegan(args, todo, translator, record):
    bs = translator.batch_size
    for start in range(0, len(todo), bs):
        batch, imgs = [], []
        for im in todo[start:start + bs]:
            img, why = read_image(osp.join(args.img_dir, im['file_name']))
            if img is None:
                record(dict(image_id=im['id'], file_name=im['file_name'],
                            status='failed', reason=why))
            else:
                batch.append(im)
                imgs.append(img)
        if not imgs:
            continue
        for im, out in zip(batch, translator(imgs)):
            data = encode_image(out, im['file_name'], args.jpeg_quality)
            atomic_write_bytes(osp.join(args.out_img_dir, im['file_name']), data)
            record(dict(image_id=im['id'], file_name=im['file_name'],
                        status='ok', params=translator.describe(),
                        sha256=sha256_bytes(data)))


def _finalise(args, data, images, sig, ranges, merge):
    """Write the annotation file, manifest and failure list from the journals."""
    sdir = state_dir(args.out_img_dir)
    if merge:
        runs = sorted(glob.glob(osp.join(glob.escape(sdir), 'journal-*-of-*.run.json')))
        if not runs:
            raise InputError(f'{sdir}: no shard journals to merge')
        counts = {int(osp.basename(p).split('-of-')[1].split('.')[0])
                  for p in runs}
        if len(counts) != 1:
            raise InputError(f'{sdir}: journals from different shard counts '
                             f'{sorted(counts)}; remove the stale ones')
        n = counts.pop()
    else:
        n = 1
    recs = {}
    for i in range(n):
        jp = journal_path(args.out_img_dir, (i, n))
        sp = jp[:-len('.jsonl')] + '.run.json'
        if not osp.isfile(sp):
            raise InputError(f'{sp}: shard {i}/{n} has not been run')
        with open(sp) as f:
            other = json.load(f)
        # A merge does not rebuild the backend; its settings come from the run.
        if {k: v for k, v in other.items() if k != 'backend_settings'} != \
                {k: v for k, v in sig.items() if k != 'backend_settings'}:
            raise InputError(f'{sp}: shard {i}/{n} ran with different settings'
                             ' than these arguments')
        backend_settings = other['backend_settings']
        recs.update(read_journal(jp))
    missing = [im for im in images if json.dumps(im['id']) not in recs]
    if missing:
        raise InputError(f'{len(missing)} image(s) not converted yet (first: '
                         f'{missing[0]["file_name"]}); finish the shards '
                         'with --resume')
    ok, failed = [], []
    for im in images:
        r = recs[json.dumps(im['id'])]
        (ok if r['status'] == 'ok' else failed).append(r)
    from lowlight_mm import __version__
    info = dict(backend=args.backend, version=__version__, seed=args.seed,
                preset=args.preset, ranges=ranges,
                jpeg_quality=args.jpeg_quality,
                source=osp.basename(args.ann),
                backend_settings=backend_settings)
    if args.backend == 'cyclegan_turbo':
        info.pop('ranges')
        info.pop('preset')
    out = build_output_annotations(data, {r['image_id'] for r in ok},
                                   args.person_only, info)
    atomic_write_text(args.out_ann, json.dumps(out))
    man = ''.join(json.dumps(dict(file_name=r['file_name'],
                                  image_id=r['image_id'], params=r['params'],
                                  sha256=r['sha256']), sort_keys=True) + '\n'
                  for r in ok)
    atomic_write_text(osp.join(args.out_img_dir, 'manifest.jsonl'), man)
    fails = ''.join(json.dumps(dict(file_name=r['file_name'],
                                    image_id=r['image_id'],
                                    reason=r['reason']), sort_keys=True) + '\n'
                    for r in failed)
    atomic_write_text(osp.join(args.out_img_dir, 'failures.jsonl'), fails)
    print(f'coco_to_night: {len(ok)} image(s) converted, {len(failed)} '
          f'failed; wrote {args.out_ann}')
    for r in failed[:10]:
        print(f'coco_to_night: failed: {r["file_name"]}: {r["reason"]}')
    if len(failed) > 10:
        print(f'coco_to_night: ... {len(failed) - 10} more in failures.jsonl')
    return EXIT_FAILED if failed else EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
