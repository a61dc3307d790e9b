"""The model zoo in the checkout: every published weight a clone can load, as the metafiles say."""
import hashlib
import os
import os.path as osp
import re
import subprocess

import pytest
import yaml

ROOT = osp.dirname(osp.dirname(osp.abspath(__file__)))
PUBLISHED = re.compile(r'^(?P<name>.+)_(?P<date>\d{8})-(?P<sha8>[0-9a-f]{8})\.pth$')


def _entries():
    with open(osp.join(ROOT, 'model-index.yml')) as f:
        imports = yaml.safe_load(f)['Import']
    out = []
    for rel in imports:
        with open(osp.join(ROOT, rel)) as f:
            out += [(rel, m) for m in yaml.safe_load(f)['Models']]
    return out


WEIGHTED = [(rel, m) for rel, m in _entries() if m.get('Weights')]


def test_the_zoo_publishes_the_miniatures_three_models():
    names = {m['Name'] for _, m in WEIGHTED}
    assert {'sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96',
            'sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96',
            'stgcn_toy5-lit-keypoint-2d'} <= names


@pytest.mark.parametrize('rel, entry', WEIGHTED, ids=[m['Name'] for _, m in WEIGHTED])
def test_every_weights_path_is_in_the_checkout_and_matches_its_sha256(rel, entry):
    w = entry['Weights']
    assert '://' not in w, f'{rel}: {entry["Name"]}: weights must ship in checkpoints/, got {w}'
    assert w.startswith('checkpoints/'), w
    path = osp.join(ROOT, w)
    assert osp.isfile(path), f'{rel}: {w} is not in the checkout'
    with open(path, 'rb') as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    assert sha == entry['Weights SHA256'], f'{w}: sha256 {sha}, metafile says {entry["Weights SHA256"]}'
    m = PUBLISHED.match(osp.basename(w))
    assert m and m['name'] == entry['Name'] and m['sha8'] == sha[:8], osp.basename(w)
    # A clean clone has only what git tracks. `.git` is a directory in a clone and a
    # file in a worktree; git answers for both. Outside a checkout (an unpacked sdist)
    # the question has no answer, and the suite's skip policy allows no skip: say so.
    inside = subprocess.run(['git', 'rev-parse', '--is-inside-work-tree'], cwd=ROOT,
                            capture_output=True, text=True)
    assert inside.returncode == 0 and inside.stdout.strip() == 'true', \
        f'{ROOT} is not a git checkout: whether a clone has {w} cannot be checked here'
    r = subprocess.run(['git', 'ls-files', '--error-unmatch', w], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, f'{w} is not tracked by git: a clone would not have it'


def test_the_checkpoints_folder_stays_small_and_holds_only_zoo_weights():
    d = osp.join(ROOT, 'checkpoints')
    files = sorted(f for f in os.listdir(d) if not f.startswith('.'))
    assert files == sorted(osp.basename(m['Weights']) for _, m in WEIGHTED)
    assert sum(osp.getsize(osp.join(d, f)) for f in files) < 10 * 2 ** 20  # a few MB in all


@pytest.mark.parametrize('rel, entry', WEIGHTED, ids=[m['Name'] for _, m in WEIGHTED])
def test_a_zoo_checkpoint_loads_through_the_sha256_check(rel, entry, tmp_path):
    import torch

    import lowlight_mm  # noqa: F401  (installs the check into mmengine's loader)
    from lowlight_mm.checkpoint import CheckpointHashError
    from mmengine.runner.checkpoint import CheckpointLoader
    ckpt = CheckpointLoader.load_checkpoint(osp.join(ROOT, entry['Weights']), map_location='cpu')
    assert ckpt['state_dict'] and all(torch.is_tensor(v) for v in ckpt['state_dict'].values())
    bad = tmp_path / osp.basename(entry['Weights'])
    data = bytearray(open(osp.join(ROOT, entry['Weights']), 'rb').read())
    data[-1] ^= 0xFF
    bad.write_bytes(bytes(data))
    with pytest.raises(CheckpointHashError):
        CheckpointLoader.load_checkpoint(str(bad), map_location='cpu')


def _run(args, timeout=900):
    import sys
    env = dict(os.environ, OMP_NUM_THREADS='1')
    r = subprocess.run([sys.executable, *map(str, args)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return r


def _entry(name):
    return next(m for _, m in WEIGHTED if m['Name'] == name)


def test_the_zoo_st_gcn_carries_the_toy_action_class_names_in_label_order():
    """The published ST-GCN names its five scores itself (meta['dataset_meta']['classes'],
    where mmengine's Runner keeps them): ActionStream and video_actions.py need no --labels.
    The names are the toy action dataset's own list, whose index is the training label."""
    from lowlight_mm.apis.action_model import checkpoint_classes
    from lowlight_mm.datasets.toy_actions import ACTIONS
    stgcn = _entry('stgcn_toy5-lit-keypoint-2d')
    classes = checkpoint_classes(osp.join(ROOT, stgcn['Weights']))
    assert classes == list(ACTIONS)
    assert classes[4] == 'stand up' and len(classes) == 5  # the head's num_classes


def _assert_row(got, prefix, row):
    """Every metric of a metafile Results row is re-measured, to 0.001."""
    measured = {k.split('/', 1)[1]: v for k, v in got.items() if k.split('/', 1)[0] == prefix}
    assert set(row['Metrics']) <= set(measured), (row['Dataset'], sorted(measured))
    off = {k: (measured[k], v) for k, v in row['Metrics'].items() if abs(measured[k] - v) > 0.001}
    assert not off, f"{row['Dataset']}: measured vs metafile {off}"


@pytest.fixture(scope='module')
def toy_val_day_night(tmp_path_factory):
    """The demo's pose test data (tools/demo/run_demo.py, stages world and night): the
    toy val split (make_toy_coco.py, 200 images, seed 0) and its night twin (seed 0)."""
    data = tmp_path_factory.mktemp('zoo') / 'toy_coco'
    _run(['tools/dataset_converters/make_toy_coco.py', '--out', data, '--num-train', 1,
          '--num-val', 200, '--seed', 0])
    _run(['tools/dataset_converters/coco_to_night.py', '--ann', f'{data}/annotations/toy_val.json',
          '--img-dir', f'{data}/images/val', '--out-img-dir', f'{data}/images/val_night',
          '--out-ann', f'{data}/annotations/toy_val_night.json', '--seed', 0])
    return data


POSE_MODELS = ['sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96',  # M_b
               'sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96']  # M_a


@pytest.mark.slow
@pytest.mark.parametrize('name', POSE_MODELS, ids=['M_b', 'M_a'])
def test_tools_test_on_toy_val_day_and_night_gives_the_metafiles_rows(name, toy_val_day_night,
                                                                      tmp_path):
    """What a fresh clone runs: `tools/test.py` with the day+night test config and
    `checkpoints/<model>.pth` on the toy val split and its night twin gives both
    Results rows the metafile lists, every metric to 0.001."""
    import json
    entry, data = _entry(name), toy_val_day_night
    out = tmp_path / 'metrics.json'
    _run(['tools/test.py', 'configs/pose/sikr_fastpose-r18w12_toy-day-night-test-128x96.py',
          entry['Weights'], '--work-dir', tmp_path / 'wd', '--out', out, '--cfg-options',
          f'test_dataloader.dataset.data_root={data}/',
          f'test_dataloader.dataset.bbox_file={data}/annotations/toy_val_dets.json',
          f'test_evaluator.0.ann_file={data}/annotations/toy_val.json',
          f'test_evaluator.1.ann_file={data}/annotations/toy_val.json',
          f'test_evaluator.0.outfile_prefix={tmp_path}/scores/day',
          f'test_evaluator.1.outfile_prefix={tmp_path}/scores/night'])
    got = json.load(open(out))
    rows = entry['Results']
    assert [('night' in r['Dataset']) for r in rows] == [False, True], rows
    _assert_row(got, 'coco', rows[0])
    _assert_row(got, 'coco-night', rows[1])


@pytest.mark.slow
def test_the_stgcn_on_m_bs_poses_of_the_well_lit_val_clips_gives_the_metafiles_top1(tmp_path):
    """The ST-GCN's row, as the demo's zoo recipe measures it: the well-lit val clips
    (make_toy_videos.py, 40 clips of 24 frames, seed 0), M_b's poses of them
    (extract_poses.py), then `tools/test.py` with the published ST-GCN."""
    import json
    stgcn, mb = _entry('stgcn_toy5-lit-keypoint-2d'), _entry(POSE_MODELS[0])
    videos, poses = tmp_path / 'videos', tmp_path / 'lit_val_M_b.pkl'
    _run(['tools/dataset_converters/make_toy_videos.py', '--out', videos, '--sets', 'lit_val',
          '--lit-val', 40, '--frames', 24, '--seed', 0])
    s = videos / 'lit_val'
    _run(['tools/dataset_converters/extract_poses.py', s / 'videos', '--boxes', s / 'boxes.json',
          '--labels', s / 'labels.json', '--pose-config', mb['Config'],
          '--pose-checkpoint', mb['Weights'], '--split-name', 'lit_val', '--out', poses,
          '--no-progress'])
    out = tmp_path / 'metrics.json'
    _run(['tools/test.py', stgcn['Config'], stgcn['Weights'], '--work-dir', tmp_path / 'wd',
          '--out', out, '--cfg-options', f'test_dataloader.dataset.ann_file={poses}'])
    got = json.load(open(out))
    (row,) = stgcn['Results']
    _assert_row(got, 'acc', row)
