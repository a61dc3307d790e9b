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
    if osp.isdir(osp.join(ROOT, '.git')):  # a clean clone has only what git tracks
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


@pytest.mark.slow
def test_tools_test_on_the_toy_val_split_gives_the_metafiles_ap(tmp_path):
    """What a fresh clone runs: `tools/test.py <config> checkpoints/<M_b>.pth` on the toy val
    split (make_toy_coco.py's, seed 0) gives the AP the metafile lists, to 0.001."""
    import json
    import sys
    entry = next(m for _, m in WEIGHTED
                 if m['Name'] == 'sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96')
    want = next(r['Metrics']['AP'] for r in entry['Results'] if 'night' not in r['Dataset'])
    data = tmp_path / 'toy_coco'
    env = dict(os.environ, OMP_NUM_THREADS='1')
    subprocess.run([sys.executable, 'tools/dataset_converters/make_toy_coco.py', '--out',
                    str(data), '--num-train', '1', '--num-val', '200', '--seed', '0'],
                   cwd=ROOT, env=env, check=True, capture_output=True, timeout=600)
    out = tmp_path / 'metrics.json'
    r = subprocess.run([sys.executable, 'tools/test.py', entry['Config'], entry['Weights'],
                        '--work-dir', str(tmp_path / 'wd'), '--out', str(out), '--cfg-options',
                        f'test_dataloader.dataset.data_root={data}/',
                        f'test_dataloader.dataset.bbox_file={data}/annotations/toy_val_dets.json',
                        f'test_evaluator.ann_file={data}/annotations/toy_val.json'],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    got = json.load(open(out))['coco/AP']
    assert abs(got - want) <= 0.001, (got, want)
