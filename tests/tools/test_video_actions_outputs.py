"""Through video_actions.py: no output destroyed by a failed run, a stopped one keeps
what it wrote, locations checked before any model.

The pose and action models are the zoo's trained checkpoints (checkpoints/).
``/proc`` stands for a folder nothing can be written into: creating a file
there fails for every user, root included (a chmod 0555 folder does not stop root).
"""
import json
import os
import os.path as osp
import subprocess
import sys

import pytest

from helpers import ROOT, ZOO_M_B, ZOO_STGCN, load_tool
from lowlight_mm.apis.video_job import SourceFrames, StopSignals, run_video_actions
from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video
from lowlight_mm.utils.cli import cli_main

POSE_CFG, POSE_CKPT = ZOO_M_B
ACT_CFG, ACT_CKPT = ZOO_STGCN
CAM = ['--camera', '320', '320', '160', '120', '1.2', '0.3']
OLD = b'{"frame": 0, "old": true}\n' * 1000  # a previous run's events file


@pytest.fixture(scope='module')
def va(tmp_path_factory):
    d = tmp_path_factory.mktemp('safety')
    toy = write_toy_video(str(d / 'clip.avi'), [ToyActor('drink', (0.4, 0.5))], 10, seed=4)
    (d / 'boxes.json').write_text(json.dumps(boxes_records('clip', toy.boxes)))
    (d / 'bad.avi').write_bytes(b'not a video at all' * 100)
    (d / 'bad.json').write_text(json.dumps(boxes_records('bad', toy.boxes)))
    return dict(dir=d, tool=load_tool('demo/video_actions.py'))


def _args(va, *extra, source='clip'):
    d = va['dir']
    return [str(d / f'{source}.avi'), '--boxes', str(d / f'{source if source == "bad" else "boxes"}.json'),
            '--pose-config', POSE_CFG, '--pose-checkpoint', POSE_CKPT, '--action-config',
            ACT_CFG, '--action-checkpoint', ACT_CKPT, '--labels', 'toy', '--window', '4',
            '--stride', '2', '--print-every', '0', '--backend', 'torch', *extra]


def _temps(folder):
    return sorted(n for n in os.listdir(folder) if n.startswith('.tmp-'))


# -- a failed run leaves the previous files as they were ---------------------------------
def test_an_unreadable_source_leaves_the_previous_events_file(va, tmp_path, capsys):
    ev = tmp_path / 'ev.jsonl'
    ev.write_bytes(OLD)
    assert va['tool'].main(_args(va, '--out-jsonl', str(ev), source='bad')) == 2
    assert 'cannot open the video' in capsys.readouterr().err
    assert ev.read_bytes() == OLD and _temps(tmp_path) == []


def test_a_run_failing_midway_leaves_every_previous_output(va, tmp_path, monkeypatch):
    tool = va['tool']
    ev, video, cm = tmp_path / 'ev.jsonl', tmp_path / 'out.avi', tmp_path / 'cm'
    ev.write_bytes(OLD)
    video.write_bytes(b'previous video')
    cm.mkdir()
    (cm / 'costmap_000000.yaml').write_text('previous map\n')
    real = SourceFrames.__iter__

    def failing(self):
        for i, fr in enumerate(real(self)):
            if i == 6:
                raise RuntimeError('disk on fire')
            yield fr

    monkeypatch.setattr(SourceFrames, '__iter__', failing)
    with pytest.raises(RuntimeError, match='disk on fire'):
        tool.main(_args(va, '--out-jsonl', str(ev), '--out-video', str(video), '--costmap',
                        str(cm), '--costmap-every', '2', '--ros2-bag', str(tmp_path / 'b.mcap'),
                        *CAM))
    assert ev.read_bytes() == OLD and video.read_bytes() == b'previous video'
    assert sorted(os.listdir(cm)) == ['costmap_000000.yaml']
    assert (cm / 'costmap_000000.yaml').read_text() == 'previous map\n'
    assert not (tmp_path / 'b.mcap').exists() and _temps(tmp_path) == [] and _temps(cm) == []


def test_an_unwritable_video_leaves_the_previous_events_file(va, tmp_path, capsys):
    ev = tmp_path / 'ev.jsonl'
    ev.write_bytes(OLD)
    (tmp_path / 'afile').write_text('x')
    assert va['tool'].main(_args(va, '--out-jsonl', str(ev), '--out-video',
                                 str(tmp_path / 'afile' / 'out.avi'))) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--out-video' in err[0] and 'afile' in err[0]
    assert ev.read_bytes() == OLD


_SIGTERM_DRIVER = r'''
import os, signal, sys
sys.path.insert(0, {tests!r})
from helpers import load_tool
import lowlight_mm.apis.outputs as outputs
from lowlight_mm.apis.video_job import SourceFrames
tool = load_tool('demo/video_actions.py')
real_iter, real_draw, drawn = SourceFrames.__iter__, outputs.draw_event, []
def term():
    os.kill(os.getpid(), signal.SIGTERM)  # a service manager stops the run
def reading(self):
    for i, fr in enumerate(real_iter(self)):
        if i == 5:
            term()  # while the source is read
        yield fr
def drawing(image, event):
    drawn.append(event['frame'])
    if len(drawn) == 5:
        term()  # while an event is written: its line is out, its video frame not yet
    return real_draw(image, event)
if {where!r} == 'reading':
    SourceFrames.__iter__ = reading
else:
    outputs.draw_event = drawing
sys.exit(tool.main({args!r}))
'''


@pytest.mark.parametrize('where', ['reading', 'writing'])
def test_sigterm_still_moves_what_was_written_into_place(va, tmp_path, where):
    """SIGTERM is a clean stop between two events, whether it comes while the source
    is read or while an event is being written: every output ends on the same event."""
    ev, video, cm = tmp_path / 'ev.jsonl', tmp_path / 'out.avi', tmp_path / 'cm'
    ev.write_bytes(OLD)
    args = _args(va, '--out-jsonl', str(ev), '--out-video', str(video), '--costmap', str(cm),
                 '--costmap-every', '2', '--ros2-bag', str(tmp_path / 'b.mcap'), *CAM)
    code = _SIGTERM_DRIVER.format(tests=osp.join(ROOT, 'tests'), args=args, where=where)
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=600, env=dict(os.environ, OMP_NUM_THREADS='1'))
    assert r.returncode == 0, r.stderr[-2000:]
    assert '; interrupted' in r.stdout
    frames = [json.loads(ln)['frame'] for ln in ev.read_text().splitlines()]
    assert frames == list(range(len(frames))) and 4 <= len(frames) <= 6
    if where == 'writing':  # the event being written when the signal came is whole
        assert len(frames) == 5
    import cv2
    cap = cv2.VideoCapture(str(video))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(frames)
    cap.release()
    names = sorted(os.listdir(cm))
    assert names and all(n.startswith('costmap_') for n in names)
    assert (tmp_path / 'b.mcap').stat().st_size > 0 and _temps(tmp_path) == []


def test_a_stop_signal_inside_a_write_waits_for_its_end():
    stop, done = StopSignals(), []
    with pytest.raises(KeyboardInterrupt):
        with stop.hold():
            stop.handler(15, None)  # SIGTERM mid-write: kept, not raised
            done.append('the write ends')
    assert done == ['the write ends'] and not stop.pending
    with stop.hold(then_stop=False):  # moving the outputs into place: never torn
        stop.handler(15, None)
    with pytest.raises(KeyboardInterrupt):
        stop.handler(15, None)  # outside a write: at once


# -- output locations checked before any work, one line, exit 2 ---------------------------
def _building_nothing(tool):
    """The tool's main (its argparse, then run_video_actions, one line on a bad input) with a
    ``build`` that fails the test if it is called: no model may be built before the checks."""
    def boom(*a, **k):
        raise AssertionError('work started before the output location was checked')
    return cli_main(lambda argv: run_video_actions(tool.parse_args(argv), build=boom),
                    prog='video_actions')


def test_video_actions_makes_a_missing_output_folder(va, tmp_path, capsys):
    ev = tmp_path / 'missing' / 'sub' / 'e.jsonl'
    assert va['tool'].main(_args(va, '--out-jsonl', str(ev), '--max-frames', '3')) == 0
    assert len(ev.read_text().splitlines()) == 3


@pytest.mark.parametrize('option', ['--out-jsonl', '--out-video', '--costmap', '--ros2-bag'])
@pytest.mark.parametrize('where', ['proc', 'under_a_file'])
def test_video_actions_refuses_an_unwritable_output_before_any_model(va, tmp_path, capsys,
                                                                      option, where):
    (tmp_path / 'afile').write_text('x')
    base = '/proc' if where == 'proc' else str(tmp_path / 'afile')
    name = {'--out-jsonl': 'e.jsonl', '--out-video': 'v.avi', '--costmap': 'cm',
            '--ros2-bag': 'b.mcap'}[option]
    assert _building_nothing(va['tool'])(_args(va, option, osp.join(base, name), *CAM)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('video_actions: error: ') and option in err[0]
    assert base in err[0]


def test_video_actions_refuses_an_existing_bag_folder_before_any_model(va, tmp_path, capsys):
    (tmp_path / 'bag').mkdir()
    main = _building_nothing(va['tool'])
    assert main(_args(va, '--ros2-bag', str(tmp_path / 'bag'), *CAM)) == 2
    assert 'must not exist yet' in capsys.readouterr().err
    with pytest.raises(AssertionError, match='work started'):  # a new bag: past the checks
        main(_args(va, '--ros2-bag', str(tmp_path / 'new.mcap'), *CAM))
