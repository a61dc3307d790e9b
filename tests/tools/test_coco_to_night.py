"""tools/dataset_converters/coco_to_night.py: outputs, bad inputs,
determinism across workers and shards, and kill -9 + --resume."""
import copy
import json
import os
import os.path as osp
import shutil
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
from PIL import Image

from lowlight_mm.datasets import toy
from lowlight_mm.lowlight import isp
from lowlight_mm.lowlight.convert import STATE_DIR, journal_path, read_journal
from lowlight_mm.lowlight.twin import sha256_bytes

from helpers import ROOT, load_tool

TOOL = osp.join(ROOT, 'tools', 'dataset_converters', 'coco_to_night.py')


c2n = load_tool('dataset_converters/coco_to_night.py')
BAD = {'truncated.jpg': 'truncated', 'corrupt.jpg': 'not a decodable image',
       'missing.jpg': 'missing file', 'empty.jpg': 'empty file'}
ODD = ('gray.jpg', 'deep16.png', 'cmyk.jpg')


@pytest.fixture(scope='module')
def src(tmp_path_factory):
    """A toy split plus grayscale, 16-bit, CMYK, truncated, corrupt, empty
    and missing images, each with an annotation."""
    root = str(tmp_path_factory.mktemp('c2n_src'))
    coco = toy.make_split(root, 'train', 6, seed=2)
    img_dir = osp.join(root, 'images', 'train')
    base = cv2.imread(osp.join(img_dir, coco['images'][0]['file_name']))
    h, w = base.shape[:2]
    cv2.imwrite(osp.join(img_dir, 'gray.jpg'), cv2.cvtColor(base, cv2.COLOR_BGR2GRAY))
    cv2.imwrite(osp.join(img_dir, 'deep16.png'), base.astype(np.uint16) * 257)
    Image.fromarray(base[..., ::-1]).convert('CMYK').save(osp.join(img_dir, 'cmyk.jpg'))
    with open(osp.join(img_dir, coco['images'][1]['file_name']), 'rb') as f:
        data = f.read()
    with open(osp.join(img_dir, 'truncated.jpg'), 'wb') as f:
        f.write(data[:len(data) // 2])
    with open(osp.join(img_dir, 'corrupt.jpg'), 'wb') as f:
        f.write(b'\xff\xd8' + os.urandom(3000) + b'\xff\xd9')
    open(osp.join(img_dir, 'empty.jpg'), 'wb').close()
    template = coco['annotations'][0]
    for k, name in enumerate(ODD + tuple(BAD)):
        img_id = 100 + k
        coco['images'].append(dict(id=img_id, file_name=name, width=w, height=h))
        ann = dict(copy.deepcopy(template), id=1000 + k, image_id=img_id)
        coco['annotations'].append(ann)
    # A non-person annotation and an image that holds only it (--person-only).
    coco['categories'].append(dict(id=2, name='bicycle', supercategory='vehicle'))
    shutil.copy(osp.join(img_dir, coco['images'][0]['file_name']),
                osp.join(img_dir, 'bike.jpg'))
    coco['images'].append(dict(id=200, file_name='bike.jpg', width=w, height=h))
    coco['annotations'].append(dict(id=2000, image_id=200, category_id=2,
                                    bbox=[1, 1, 5, 5], area=25, iscrowd=0))
    ann_path = osp.join(root, 'annotations', 'mixed.json')
    with open(ann_path, 'w') as f:
        json.dump(coco, f)
    return dict(root=root, ann=ann_path, img_dir=img_dir, coco=coco)


def _args(src, out, *extra):
    return ['--ann', src['ann'], '--img-dir', src['img_dir'],
            '--out-img-dir', osp.join(out, 'img'),
            '--out-ann', osp.join(out, 'ann.json'), '--no-progress', *extra]


def _outputs(out):
    """Every final output file's bytes (journals excluded)."""
    files = {}
    for d, _, names in os.walk(out):
        if STATE_DIR in d:
            continue
        for n in names:
            with open(osp.join(d, n), 'rb') as f:
                files[osp.relpath(osp.join(d, n), out)] = f.read()
    return files


@pytest.fixture(scope='module')
def reference(src, tmp_path_factory):
    out = str(tmp_path_factory.mktemp('c2n_ref'))
    rc = c2n.main(_args(src, out, '--seed', '7'))
    return dict(out=out, rc=rc, files=_outputs(out))


def test_outputs_annotations_manifest_and_failures(src, reference):
    out = reference['out']
    assert reference['rc'] == c2n.EXIT_FAILED  # some images failed
    with open(osp.join(out, 'img', 'failures.jsonl')) as f:
        fails = [json.loads(line) for line in f]
    assert {r['file_name'] for r in fails} == set(BAD)
    for r in fails:
        assert BAD[r['file_name']] in r['reason']
    with open(osp.join(out, 'ann.json')) as f:
        ann = json.load(f)
    bad_ids = {im['id'] for im in src['coco']['images'] if im['file_name'] in BAD}
    expected = copy.deepcopy(src['coco'])
    expected['images'] = [im for im in expected['images'] if im['id'] not in bad_ids]
    expected['annotations'] = [a for a in expected['annotations']
                               if a['image_id'] not in bad_ids]
    info = ann['info'].pop('night_synthesis')
    assert ann == expected  # identical but for the info entry
    assert info['backend'] == 'isp' and info['seed'] == 7
    assert info['version'] == lowlight_version()
    assert info['ranges']['darkness_range'] == [0.01, 0.4]
    with open(osp.join(out, 'img', 'manifest.jsonl')) as f:
        man = [json.loads(line) for line in f]
    assert [m['image_id'] for m in man] == [im['id'] for im in expected['images']]
    for m, im in zip(man, expected['images']):
        path = osp.join(out, 'img', im['file_name'])
        assert m['file_name'] == im['file_name']
        with open(path, 'rb') as f:
            assert sha256_bytes(f.read()) == m['sha256']
        img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        assert img.shape == (im['height'], im['width'], 3)  # same geometry
        assert img.shape[:2] == cv2.imread(
            osp.join(src['img_dir'], im['file_name']), cv2.IMREAD_UNCHANGED).shape[:2]
        # The logged parameters are the ones (seed, image id) gives.
        assert m['params'] == json.loads(json.dumps(
            isp.sample_params(isp.derive_rng(7, im['id']))))
        assert 0.01 <= m['params']['k'] <= 0.4
    # The odd formats were converted, and they are dark.
    for name in ODD:
        night = cv2.imread(osp.join(out, 'img', name))
        day = cv2.imread(osp.join(src['img_dir'], name))
        assert night.mean() < day.mean()


def lowlight_version():
    from lowlight_mm import __version__
    return __version__


def test_same_bytes_across_workers_and_shards(src, reference, tmp_path):
    multi = str(tmp_path / 'multi')
    assert c2n.main(_args(src, multi, '--seed', '7', '--workers', '2')) == 3
    assert _outputs(multi) == reference['files']
    sharded = str(tmp_path / 'sharded')
    assert c2n.main(_args(src, sharded, '--seed', '7', '--shard', '1/3')) == 3
    # Merging before every shard ran names the missing work.
    assert c2n.main(_args(src, sharded, '--seed', '7', '--merge')) == 2
    assert c2n.main(_args(src, sharded, '--seed', '7', '--shard', '0/3')) in (0, 3)
    assert c2n.main(_args(src, sharded, '--seed', '7', '--shard', '2/3',
                          '--workers', '2')) in (0, 3)
    assert c2n.main(_args(src, sharded, '--seed', '7', '--merge')) == 3
    assert _outputs(sharded) == reference['files']
    other = str(tmp_path / 'other_seed')
    c2n.main(_args(src, other, '--seed', '8'))
    assert _outputs(other) != reference['files']


@pytest.mark.slow
def test_kill_9_then_resume_is_byte_identical(src, reference, tmp_path, capsys):
    out = str(tmp_path / 'killed')
    cmd = [sys.executable, TOOL, *_args(src, out, '--seed', '7',
                                        '--sleep-per-image', '0.3')]
    env = dict(os.environ, OMP_NUM_THREADS='1')
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    journal = journal_path(osp.join(out, 'img'), (0, 1))
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            if osp.isfile(journal) and len(open(journal).readlines()) >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, 'the converter finished before the kill'
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert not osp.isfile(osp.join(out, 'ann.json'))  # nothing final yet
    done = sum(r['status'] == 'ok' for r in read_journal(journal).values())
    assert 3 <= done < len(src['coco']['images']) - len(BAD)
    capsys.readouterr()
    assert c2n.main(_args(src, out, '--seed', '7', '--resume')) == 3
    assert f', {done} already done' in capsys.readouterr().out
    assert _outputs(out) == reference['files']
    # Resuming with other settings is refused.
    assert c2n.main(_args(src, out, '--seed', '8', '--resume')) == 2
    assert 'different settings' in capsys.readouterr().err


def test_person_only_and_limit(src, tmp_path):
    out = str(tmp_path / 'p')
    assert c2n.main(_args(src, out, '--person-only')) == 3
    with open(osp.join(out, 'ann.json')) as f:
        ann = json.load(f)
    assert 200 not in {im['id'] for im in ann['images']}
    assert {c['id'] for c in ann['categories']} == {1}
    assert all(a['category_id'] == 1 for a in ann['annotations'])
    out = str(tmp_path / 'l')
    assert c2n.main(_args(src, out, '--limit', '3')) == 0
    with open(osp.join(out, 'ann.json')) as f:
        ann = json.load(f)
    assert [im['id'] for im in ann['images']] == \
        [im['id'] for im in src['coco']['images'][:3]]
    assert sorted(os.listdir(osp.join(out, 'img'))) == sorted(
        [im['file_name'] for im in src['coco']['images'][:3]]
        + ['.coco_to_night', 'failures.jsonl', 'manifest.jsonl'])


def test_bad_input_exits_2_with_one_line(src, tmp_path, capsys):
    def run(*argv):
        capsys.readouterr()
        rc = c2n.main(list(argv))
        err = capsys.readouterr().err.strip()
        return rc, err

    out = str(tmp_path / 'o')
    rc, err = run(*_args(dict(src, ann=str(tmp_path / 'none.json')), out))
    assert rc == 2 and 'none.json: annotation file not found' in err
    assert len(err.splitlines()) == 1
    bad = tmp_path / 'bad.json'
    bad.write_text('{"images": [')
    rc, err = run(*_args(dict(src, ann=str(bad)), out))
    assert rc == 2 and 'bad.json: not valid JSON' in err
    bad.write_text(json.dumps(dict(images=[dict(id=1, file_name='a.jpg'),
                                           dict(id=2)])))
    rc, err = run(*_args(dict(src, ann=str(bad)), out))
    assert rc == 2 and 'images[1] must have "id" and a string "file_name"' in err
    bad.write_text(json.dumps(dict(images=[dict(id=1, file_name='../x.jpg')])))
    rc, err = run(*_args(dict(src, ann=str(bad)), out))
    assert rc == 2 and 'must be a relative path' in err
    rc, err = run(*_args(src, out, '--ranges', '{"k": 1}'))
    assert rc == 2 and 'unknown low-light range key' in err
    rc, err = run(*_args(src, out, '--backend', 'cyclegan_turbo'))
    assert rc == 2 and 'no img2img-turbo checkout' in err
    assert len(err.splitlines()) == 1
    rc, err = run(*_args(dict(src, img_dir=str(tmp_path / 'nodir')), out))
    assert rc == 2 and 'image directory not found' in err
    with pytest.raises(SystemExit) as e:
        c2n.main(_args(src, out, '--shard', '3/3'))
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        c2n.main(['--help'])
    assert e.value.code == 0
    assert 'low-light twin' in capsys.readouterr().out


def test_a_calibration_that_misses_its_tolerance_warns_on_stderr(tmp_path, capsys):
    # before: exit 0 with `within: false` only inside calibration.json
    root = str(tmp_path / 'toy')
    toy.make_split(root, 'val', 3, seed=0, first_index=0)
    stats = tmp_path / 'bright.json'
    # a target no night twin reaches: near white, almost flat
    stats.write_text(json.dumps(dict(mean=[250.0, 250.0, 250.0], std=[1.0, 1.0, 1.0])))
    out_img = tmp_path / 'night'
    rc = c2n.main(['--ann', osp.join(root, 'annotations', 'toy_val.json'),
                   '--img-dir', osp.join(root, 'images', 'val'), '--out-img-dir', str(out_img),
                   '--out-ann', str(tmp_path / 'night.json'), '--calibrate-to', str(stats),
                   '--calibrate-frames', '3', '--no-progress'])
    assert rc == 0
    rec = json.loads((out_img / 'calibration.json').read_text())
    rec = rec.get('calibration', rec)
    assert rec['within']['mean'] is False  # the fit's own record, independently of the line
    warn = [ln for ln in capsys.readouterr().err.splitlines() if 'missed its tolerance' in ln]
    assert len(warn) == 1 and str(stats) in warn[0] and 'mean off by' in warn[0]
    worst = max(abs(v) for v in rec['errors']['mean'])
    assert f'mean off by {worst:.0%} (tolerance 10%)' in warn[0]
