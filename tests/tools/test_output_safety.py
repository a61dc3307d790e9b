"""No output destroyed by a failed run (EventOutputs, the bag and costmap writers),
locations checked before the work (extract_poses.py, coco_to_night.py), temporaries named
by their owner. The same through video_actions.py: tests/tools/test_video_actions_outputs.py.

The pose model is the zoo's trained checkpoint (checkpoints/).
``/proc`` stands for a folder nothing can be written into: creating a file
there fails for every user, root included (a chmod 0555 folder does not stop root).
"""
import json
import os
import os.path as osp
import socket
import subprocess
import sys

import pytest

from helpers import ZOO_M_B, load_tool
from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video

POSE_CFG, POSE_CKPT = ZOO_M_B
OLD = b'{"frame": 0, "old": true}\n' * 1000  # a previous run's events file


@pytest.fixture(scope='module')
def va(tmp_path_factory):
    d = tmp_path_factory.mktemp('safety')
    toy = write_toy_video(str(d / 'clip.avi'), [ToyActor('drink', (0.4, 0.5))], 10, seed=4)
    (d / 'boxes.json').write_text(json.dumps(boxes_records('clip', toy.boxes)))
    (d / 'bad.avi').write_bytes(b'not a video at all' * 100)
    (d / 'bad.json').write_text(json.dumps(boxes_records('bad', toy.boxes)))
    return dict(dir=d)


def _temps(folder):
    return sorted(n for n in os.listdir(folder) if n.startswith('.tmp-'))


def _dead_pid():
    p = subprocess.Popen([sys.executable, '-c', 'pass'])
    p.wait()
    return p.pid


# -- a failed or killed run leaves the previous files as they were ----------------------
def _event(i):
    return {'frame': i, 'time': i / 30.0, 'tracks': []}


def _outputs(tmp_path):
    """An EventOutputs on ev.jsonl, out.avi and a staged costmap folder, each already
    holding a previous run's file."""
    from lowlight_mm.apis.outputs import EventOutputs
    ev, video, cm = tmp_path / 'ev.jsonl', tmp_path / 'out.avi', tmp_path / 'cm'
    ev.write_bytes(OLD)
    video.write_bytes(b'previous video')
    cm.mkdir()
    (cm / 'costmap_000000.yaml').write_text('previous map\n')
    (cm / 'keep.txt').write_text('not the run\'s\n')
    outs = EventOutputs(str(ev), str(video), 10.0)
    staged = outs.stage_dir(str(cm))
    return outs, staged, ev, video, cm


def test_event_outputs_write_nothing_in_place_until_close(tmp_path):
    import numpy as np
    outs, staged, ev, video, cm = _outputs(tmp_path)
    for i in range(3):
        outs.write(_event(i), np.zeros((48, 64, 3), np.uint8))
        open(osp.join(staged, f'costmap_{i:06d}.yaml'), 'w').write(f'map {i}\n')
    # mid-run: every previous file as it was
    assert ev.read_bytes() == OLD and video.read_bytes() == b'previous video'
    assert (cm / 'costmap_000000.yaml').read_text() == 'previous map\n'
    outs.close()
    assert [json.loads(ln)['frame'] for ln in ev.read_text().splitlines()] == [0, 1, 2]
    import cv2
    cap = cv2.VideoCapture(str(video))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    cap.release()
    assert sorted(os.listdir(cm)) == ['costmap_000000.yaml', 'costmap_000001.yaml',
                                      'costmap_000002.yaml', 'keep.txt']
    assert (cm / 'costmap_000000.yaml').read_text() == 'map 0\n'
    assert _temps(tmp_path) == [] and _temps(cm) == []
    outs.close()  # idempotent


def test_event_outputs_discard_leaves_every_previous_file(tmp_path):
    import numpy as np
    outs, staged, ev, video, cm = _outputs(tmp_path)

    class Sink:
        closed = None

        def update(self, event, frame):
            pass

        def close(self, discard=False):
            Sink.closed = discard

    outs.sinks.append(Sink())
    for i in range(3):
        outs.write(_event(i), np.zeros((48, 64, 3), np.uint8))
    open(osp.join(staged, 'costmap_000000.yaml'), 'w').write('new\n')
    outs.close(discard=True)
    assert Sink.closed is True
    assert ev.read_bytes() == OLD and video.read_bytes() == b'previous video'
    assert sorted(os.listdir(cm)) == ['costmap_000000.yaml', 'keep.txt']
    assert (cm / 'costmap_000000.yaml').read_text() == 'previous map\n'
    assert _temps(tmp_path) == [] and _temps(cm) == []


def test_a_video_no_frame_reached_leaves_the_previous_one(tmp_path):
    from lowlight_mm.apis.outputs import EventOutputs
    video = tmp_path / 'out.avi'
    video.write_bytes(b'previous video')
    EventOutputs(None, str(video), 10.0).close()
    assert video.read_bytes() == b'previous video' and _temps(tmp_path) == []


_KILLED_WRITER = r"""
import sys, time
import numpy as np
from lowlight_mm.apis.outputs import EventOutputs
outs = EventOutputs(sys.argv[1], None, 10.0)
for i in range(1000000):
    outs.write({'frame': i, 'time': i / 30.0, 'tracks': []}, None)
    if i == 50:
        print('written', flush=True)
    time.sleep(0.001)
"""


def test_kill_9_mid_run_leaves_the_previous_events_file_and_a_rerun_sweeps(tmp_path):
    # before: the events file was opened with 'w' at the start, so a killed run left it
    # truncated to the lines it had written
    import signal
    ev = tmp_path / 'ev.jsonl'
    ev.write_bytes(OLD)
    p = subprocess.Popen([sys.executable, '-c', _KILLED_WRITER, str(ev)], stdout=subprocess.PIPE,
                         text=True, env=dict(os.environ, OMP_NUM_THREADS='1'))
    assert p.stdout.readline().strip() == 'written'
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert ev.read_bytes() == OLD
    left = _temps(tmp_path)
    assert len(left) == 1 and left[0].startswith(f'.tmp-{p.pid}@')
    from lowlight_mm.apis.outputs import EventOutputs
    outs = EventOutputs(str(ev), None, 10.0)  # the rerun
    outs.write(_event(0), None)
    outs.close()
    assert [json.loads(ln)['frame'] for ln in ev.read_text().splitlines()] == [0]
    assert _temps(tmp_path) == []


# -- output locations checked before any work, one line, exit 2 ---------------------------
def _no_work(monkeypatch, tool, name):
    def boom(*a, **k):
        raise AssertionError('work started before the output location was checked')
    monkeypatch.setattr(tool, name, boom)


def test_extract_poses_refuses_an_unwritable_out_before_any_model(va, tmp_path, capsys,
                                                                   monkeypatch):
    import lowlight_mm.apis.extract as extract
    tool = load_tool('dataset_converters/extract_poses.py')
    _no_work(monkeypatch, extract, 'extraction_models')  # the tool imports it when run
    for out in ('/proc/x.pkl', '/proc/results'):
        assert tool.main([str(va['dir'] / 'clip.avi'), '--boxes', str(va['dir'] / 'boxes.json'),
                          '--pose-config', POSE_CFG, '--pose-checkpoint', POSE_CKPT,
                          '--out', out, '--no-progress']) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and '/proc' in err[0] and '--out' in err[0]


def test_coco_to_night_refuses_an_unwritable_out_ann_before_converting(tmp_path, capsys):
    from lowlight_mm.datasets.toy import make_split
    make_split(str(tmp_path / 'toy'), 'val', 3, seed=0, first_index=0)
    ann = tmp_path / 'toy' / 'annotations' / 'toy_val.json'
    tool = load_tool('dataset_converters/coco_to_night.py')
    out_img = tmp_path / 'night'
    rc = tool.main(['--ann', str(ann), '--img-dir', str(tmp_path / "toy" / "images" / "val"),
                    '--out-img-dir', str(out_img), '--out-ann', '/proc/x.json', '--no-progress'])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and '/proc' in err[0]
    assert not out_img.exists()  # not one image converted


# -- temporaries named by their owner, stale ones swept by a rerun -----------------------
def _plant(folder, suffix):
    """A stale temporary (dead pid) and a live one (pid 1, always running) in ``folder``."""
    host = socket.gethostname().replace('~', '_')
    stale = folder / f'.tmp-{_dead_pid()}@{host}~abc{suffix}'
    live = folder / f'.tmp-1@{host}~def{suffix}'
    stale.write_bytes(b'x')
    live.write_bytes(b'y')
    return stale, live


def test_the_bag_temporary_names_its_owner_and_a_rerun_sweeps_stale_ones(tmp_path):
    from lowlight_mm.fileio import owned_prefix
    from lowlight_mm.social.bag import BagWriter
    stale, live = _plant(tmp_path, '.mcap')
    w = BagWriter(str(tmp_path / 'b.mcap'))
    mine = [n for n in _temps(tmp_path) if n.startswith(owned_prefix())]
    assert len(mine) == 1 and mine[0].endswith('.mcap')
    w.close()
    assert not stale.exists() and live.exists() and (tmp_path / 'b.mcap').exists()


def test_the_costmap_video_temporary_names_its_owner(tmp_path):
    import numpy as np
    from lowlight_mm.fileio import owned_prefix
    from lowlight_mm.social.camera import GroundCamera
    from lowlight_mm.social.costmap import GridSpec
    from lowlight_mm.social.stream import CostmapWriter
    stale, live = _plant(tmp_path, '.avi')
    w = CostmapWriter(str(tmp_path / 'maps'), GroundCamera.from_intrinsics(320, 320, 160, 120,
                                                                             1.2, 0.3),
                      GridSpec.from_extent(0, -4, 8, 8, 0.05), video=str(tmp_path / 'v.avi'),
                      fourcc='MJPG')
    w.update({'frame': 0, 'time': 0.0, 'tracks': []}, np.zeros((240, 320, 3), np.uint8))
    mine = [n for n in _temps(tmp_path) if n.startswith(owned_prefix())]
    assert len(mine) == 1 and mine[0].endswith('.avi')
    w.close()
    assert not stale.exists() and live.exists() and (tmp_path / 'v.avi').exists()





def test_the_onnx_export_temporary_names_its_owner(tmp_path, monkeypatch):
    import numpy as np
    import torch
    from lowlight_mm.apis.backends import export_onnx
    from lowlight_mm.fileio import owned_prefix
    stale, live = _plant(tmp_path, '.onnx')
    seen = []

    def fake_export(module, args, path, **kw):
        seen.append(osp.basename(path))
        open(path, 'wb').write(b'onnx')

    monkeypatch.setattr(torch.onnx, 'export', fake_export)
    export_onnx(torch.nn.Identity(), np.zeros((1, 3, 4, 4), np.float32),
                str(tmp_path / 'net.onnx'), ['out'])
    assert len(seen) == 1 and seen[0].startswith(owned_prefix()) and seen[0].endswith('.onnx')
    assert not stale.exists() and live.exists() and (tmp_path / 'net.onnx').read_bytes() == b'onnx'


@pytest.mark.parametrize('option, path', [('--out', '/proc/m.json'), ('--dump', '/proc/p.pkl'),
                                          ('--show-dir', '/proc/vis')])
def test_tools_test_refuses_an_unwritable_output_before_the_run(tmp_path, capsys, monkeypatch,
                                                                option, path):
    # before: the whole test set was scored, then the metrics could not be written
    tool = load_tool('test.py')
    _no_work(monkeypatch, tool, 'run_test')
    rc = tool.main([POSE_CFG, POSE_CKPT, option, path, '--work-dir', str(tmp_path / 'wd')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith('test: error: ')
    assert option in err[0] and path in err[0]


def _converter_cases(tmp_path):
    """(tool, argv, option) for each converter, its output under /proc."""
    res = tmp_path / 'results'
    res.mkdir()
    (res / 'a.json').write_text('[]')
    split = tmp_path / 'split1_train.txt'
    split.write_text('0\t0\tDrink/Drink_1_1.mp4\n')
    return [
        ('dataset_converters/alphapose_to_mmaction.py',
         ['--results', str(res), '--label', '0', '--img-shape', '240', '320',
          '--out', '/proc/ann.pkl', '--no-progress'], '--out'),
        ('dataset_converters/arid_to_mmaction.py',
         ['--results', str(res), '--split-list', str(split), '--out', '/proc/ann.pkl',
          '--no-progress'], '--out'),
        ('dataset_converters/arid_to_mmaction.py',
         ['--results', str(res), '--split-list', str(split), '--out', str(tmp_path / 'a.pkl'),
          '--class-map', '/proc/classes.json', '--no-progress'], '--class-map'),
        ('dataset_converters/arid_to_mmaction.py',
         ['--split-list', str(split), '--write-holdout', '/proc/val.txt'], '--write-holdout'),
        ('model_converters/alphapose_to_mmpose.py', [POSE_CKPT, '/proc/fastpose.pth'], 'dst'),
        ('model_converters/publish_model.py', [POSE_CKPT, '/proc/zoo/model'], 'out_prefix'),
    ]


@pytest.mark.parametrize('case', range(6))
def test_every_converter_refuses_an_unwritable_output_before_reading(tmp_path, capsys,
                                                                      monkeypatch, case):
    import lowlight_mm.apis.skeleton_conversion as bcli
    import lowlight_mm.checkpoint as ck
    rel, argv, option = _converter_cases(tmp_path)[case]

    def boom(*a, **k):
        raise AssertionError('the work started before the output location was checked')

    # the work each tool does before it writes: read the results, read the checkpoint
    for mod, name in ((bcli, 'convert_and_write'), (ck, 'read_checkpoint'),
                      (ck, 'publish_checkpoint')):
        monkeypatch.setattr(mod, name, boom)
    tool = load_tool(rel)
    for name in ('convert_and_write', 'build_jobs', 'holdout_lines', 'convert', 'find_results'):
        if hasattr(tool, name):
            monkeypatch.setattr(tool, name, boom)
    assert tool.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0] and '/proc' in err[0] and \
        'cannot write there' in err[0], err


def test_tools_train_refuses_an_unwritable_work_dir_before_building(tmp_path, capsys,
                                                                    monkeypatch):
    tool = load_tool('train.py')
    _no_work(monkeypatch, tool, 'build_runner')
    assert tool.main([POSE_CFG, '--work-dir', '/proc/wd']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('train: error: --work-dir /proc/wd: ')


def test_the_int8_quantisation_temporary_names_its_owner(tmp_path, monkeypatch):
    import numpy as np
    import onnxruntime.quantization as q
    from lowlight_mm.apis.backends import export_onnx, quantize_onnx
    from lowlight_mm.fileio import owned_prefix
    import torch
    src = export_onnx(torch.nn.Conv2d(3, 2, 1), np.zeros((1, 3, 4, 4), np.float32),
                      str(tmp_path / 'src' / 'net.onnx'), ['out'])
    stale, live = _plant(tmp_path, '.onnx')
    seen = []

    def fake_quantize(model_input, model_output, reader, **kw):
        seen.append(osp.basename(model_output))
        open(model_output, 'wb').write(b'int8')

    monkeypatch.setattr(q, 'quantize_static', fake_quantize)
    quantize_onnx(src, str(tmp_path / 'net_int8.onnx'), [np.zeros((1, 3, 4, 4), np.float32)])
    assert len(seen) == 1 and seen[0].startswith(owned_prefix()) and seen[0].endswith('.onnx')
    assert not stale.exists() and live.exists()
    assert (tmp_path / 'net_int8.onnx').read_bytes() == b'int8'
