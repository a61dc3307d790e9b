"""The extraction job: inputs, labels, shards, resume and failures (with a stand-in pose model)."""
import json
import os
import os.path as osp
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from lowlight_mm.apis.alphapose_writer import alphapose_records
from lowlight_mm.apis.boxes import read_boxes
from lowlight_mm.apis.extract import PoseExtractor, run_extraction
from lowlight_mm.apis.extract_inputs import (ExtractInputError, VideoInput, assign_labels,
                                             collect_inputs, find_inputs, is_arid_list,
                                             read_video_list)
from lowlight_mm.apis.fingerprint import fingerprint
from lowlight_mm.apis.inference import PosePrediction
from lowlight_mm.bridge.readers import read_alphapose
from lowlight_mm.testing.videos import (ToyActor, boxes_records, render_toy_frames,
                                            write_video)
from lowlight_mm.jobs import parse_shard, select_shard


class BoxPose:
    """A stand-in pose model: joint j of a person sits at a known place in its box."""
    num_keypoints = 17

    def __init__(self):
        self.calls = 0

    def __call__(self, images, boxes):
        self.calls += 1
        out = []
        frac = np.linspace(0, 1, 17, dtype=np.float32)
        for b in boxes:
            b = np.asarray(b, np.float32).reshape(-1, 5)
            kp = np.stack([b[:, None, 0] + frac * (b[:, None, 2] - b[:, None, 0]),
                           b[:, None, 1] + frac * (b[:, None, 3] - b[:, None, 1])], -1)
            out.append(PosePrediction(kp.astype(np.float32), np.full((len(b), 17), 0.75,
                                                                     np.float32),
                                      b[:, :4], b[:, 4]))
        return out


@pytest.fixture
def clips(tmp_path):
    root = tmp_path / 'clips'
    recs = []
    for i, (name, n) in enumerate([('a.avi', 6), ('sub/b.mp4', 5), ('c', 4)]):
        vid = render_toy_frames([ToyActor('drink', (0.3, 0.4))], n, seed=i)
        write_video(str(root / name), vid.frames)
        recs += boxes_records(osp.splitext(name)[0], vid.boxes, score=0.9)
    (root / 'bad.mp4').write_bytes(b'junk' * 50)
    boxes = tmp_path / 'boxes.json'
    boxes.write_text(json.dumps(recs))
    return root, str(boxes)


def test_find_inputs_ids_and_kinds(clips):
    root, _ = clips
    inputs = find_inputs(str(root))
    assert [v.id for v in inputs] == ['a', 'bad', 'c', 'sub/b']
    assert osp.isdir(inputs[2].path) and inputs[3].path.endswith('b.mp4')
    assert [v.id for v in find_inputs(str(root / 'c'))] == ['c']  # a frame folder itself
    with pytest.raises(ExtractInputError, match='no such file'):
        find_inputs(str(root / 'missing'))


def test_video_list_plain_and_arid(tmp_path):
    lst = tmp_path / 'list.txt'
    lst.write_text('# comment\nDrink/Drink_1_1.avi\n\nclips/c\n')
    got = read_video_list(str(lst), root='/data')
    assert [(n, v.id, v.path, v.label) for n, v in got] == [
        (2, 'Drink/Drink_1_1', '/data/Drink/Drink_1_1.avi', None),
        (4, 'clips/c', '/data/clips/c', None)]
    lst.write_text('0\t0\tDrink/Drink_1_1.avi\n1\t1\tJump/Jump_2_1.avi\n')
    got = read_video_list(str(lst))
    assert [(v.id, v.label) for _, v in got] == [('Drink/Drink_1_1', 0), ('Jump/Jump_2_1', 1)]
    assert got[0][1].path == osp.join(str(tmp_path), 'Drink/Drink_1_1.avi')
    lst.write_text('0\tx\tDrink/Drink_1_1.avi\n')
    with pytest.raises(ExtractInputError, match='line 1'):
        read_video_list(str(lst))


def test_an_arid_list_keeps_arid5_relabelled_or_every_class(tmp_path):
    lst = tmp_path / 'split2_test.txt'
    # ARID labels: Drink 0, Pour 3, Sit 6, Stand 7; ARID-5 order: Drink Jump Pick Sit Stand
    lst.write_text('0\t0\tDrink/Drink_1_1.avi\n1\t3\tPour/Pour_2_1.avi\n'
                   '2\t6\tSit/Sit_1_4.avi\n3\t7\tStand/Stand_3_1.avi\n')
    assert is_arid_list(str(lst))
    inputs, split = collect_inputs(str(lst), video_root='/arid')
    assert split == 'test2'
    assert [(v.id, v.path, v.label) for v in inputs] == [
        ('Drink/Drink_1_1', '/arid/Drink/Drink_1_1.avi', 0),
        ('Sit/Sit_1_4', '/arid/Sit/Sit_1_4.avi', 3),
        ('Stand/Stand_3_1', '/arid/Stand/Stand_3_1.avi', 4)]
    inputs, _ = collect_inputs(str(lst), video_root='/arid', all_classes=True)
    assert [(v.id, v.label) for v in inputs] == [
        ('Drink/Drink_1_1', 0), ('Pour/Pour_2_1', 3), ('Sit/Sit_1_4', 6),
        ('Stand/Stand_3_1', 7)]
    lst.write_text('0\t3\tPour/Pour_2_1.avi\n')
    with pytest.raises(ExtractInputError, match='no clip of the ARID-5 classes'):
        collect_inputs(str(lst))


def test_collect_inputs_of_a_plain_list_a_folder_and_a_file(tmp_path):
    lst = tmp_path / 'videos.txt'
    lst.write_text('a.avi\n# a comment\nframes/c\n')
    assert not is_arid_list(str(lst))
    inputs, split = collect_inputs(str(lst))
    assert split == 'test'
    assert [(v.id, v.path, v.label) for v in inputs] == [
        ('a', str(tmp_path / 'a.avi'), None), ('frames/c', str(tmp_path / 'frames/c'), None)]
    (tmp_path / 'mixed.txt').write_text('0\t0\tDrink/Drink_1_1.avi\nb.mp4\n')
    assert not is_arid_list(str(tmp_path / 'mixed.txt'))
    (tmp_path / 'empty.txt').write_text('\n# nothing\n')
    assert not is_arid_list(str(tmp_path / 'empty.txt'))
    clip = tmp_path / 'clips' / 'x.mp4'
    clip.parent.mkdir()
    clip.write_bytes(b'')
    assert [(v.id, v.path) for v in collect_inputs(str(clip))[0]] == [('x', str(clip))]
    assert [v.id for v in collect_inputs(str(clip.parent))[0]] == ['x']


def test_assign_labels_by_id_base_name_or_one_for_all(tmp_path):
    def inputs():
        return [VideoInput('Drink/Drink_1_1', '/v/Drink_1_1.avi'), VideoInput('b', '/v/b.mp4'),
                VideoInput('c', '/v/c', label=7)]
    labels = tmp_path / 'labels.csv'
    labels.write_text('frame_dir,label\nDrink_1_1,2\nb,0\n')
    kept, errors = assign_labels(inputs(), str(labels))
    assert [(v.id, v.label) for v in kept] == [('Drink/Drink_1_1', 2), ('b', 0)]
    assert errors == [f"/v/c: video 'c' is not in --labels {labels}"]
    kept, errors = assign_labels(inputs(), label=4)
    assert [v.label for v in kept] == [4, 4, 4] and errors == []
    kept, errors = assign_labels(inputs())  # neither: the inputs keep their own
    assert [v.label for v in kept] == [None, None, 7] and errors == []


def test_shards_partition_the_inputs():
    inputs = [VideoInput(f'v{i:02d}', '') for i in range(11)]
    parts = [_shard(inputs[::-1], i, 3) for i in range(3)]  # input order is irrelevant
    ids = [v.id for p in parts for v in p]
    assert sorted(ids) == [v.id for v in inputs] and len(ids) == len(set(ids))
    assert [len(p) for p in parts] == [4, 4, 3]
    assert parse_shard('2/3') == (2, 3)
    for bad in ('3/3', '-1/2', 'a/b', '1'):
        with pytest.raises(ExtractInputError, match='--shard'):
            parse_shard(bad, ExtractInputError)


def test_alphapose_records_roundtrip_through_the_bridge(tmp_path):
    rng = np.random.default_rng(0)
    kp = rng.uniform(0, 300, (3, 17, 2)).astype(np.float32)
    sc = rng.uniform(0.1, 0.9, (3, 17)).astype(np.float32)
    xyxy = np.float32([[1, 2, 11, 22], [5, 5, 50, 60], [0, 0, 3, 4]])
    bs = np.float32([0.9, 0.5, 0.7])
    recs = alphapose_records(np.array([0, 0, 4]), kp, sc, xyxy, bs)
    # AlphaPose's own definition: score = mean(c) + box score + 1.25 max(c)
    assert recs[1]['score'] == pytest.approx(sc[1].mean() + 0.5 + 1.25 * sc[1].max(), 1e-6)
    assert recs[2]['image_id'] == '4.jpg' and recs[0]['box'] == [1, 2, 10, 20]
    p = tmp_path / 'r.json'
    p.write_text(json.dumps(recs))
    det = read_alphapose(str(p))
    np.testing.assert_array_equal(det.frame, [0, 0, 4])
    np.testing.assert_array_equal(det.keypoints, kp)
    np.testing.assert_array_equal(det.scores, sc)
    np.testing.assert_allclose(det.box_scores, bs, atol=1e-6)


def _shard(inputs, index, count):
    """The shard extract_poses.py --shard index/count runs."""
    return select_shard(inputs, index, count, key=lambda v: v.id)


def _run(inputs, boxes_path, work, pose=None, **kw):
    pose = pose or BoxPose()
    ex = PoseExtractor(pose, boxes=read_boxes(boxes_path), chunk=2)
    fp = fingerprint(__file__, None, boxes=boxes_path)
    return run_extraction(inputs, ex, str(work), fp, progress=False, **kw), pose


def test_extract_writes_each_video_and_reports_the_corrupt_one(clips, tmp_path):
    root, boxes = clips
    inputs = find_inputs(str(root))
    summary, _ = _run(inputs, boxes, tmp_path / 'work')
    status = {r.id: r.status for r in summary.results}
    assert status == {'a': 'done', 'bad': 'failed', 'c': 'done', 'sub/b': 'done'}
    assert 'bad.mp4' in summary.failed[0].error and '\n' not in summary.failed[0].error
    det = read_alphapose(str(tmp_path / 'work' / 'sub' / 'b.json'))
    tab = read_boxes(boxes)
    # one pose per box of the file, at the place the stand-in puts joint 16: the box corner
    assert len(det) == 5
    np.testing.assert_allclose(det.keypoints[:, 16], np.stack(
        [tab.boxes('sub/b', f)[0, 2:4] for f in det.frame.tolist()]), atol=1e-4)
    man = json.loads((tmp_path / 'work' / 'manifest.json').read_text())
    assert man['videos']['bad']['status'] == 'failed'
    assert man['videos']['c'] == dict(status='done', frames=4, persons=4, img_shape=[240, 320],
                                      result='c.json', error=None, incomplete=None)


def test_resume_skips_done_videos_and_redoes_an_unfinished_one(clips, tmp_path):
    root, boxes = clips
    inputs = [v for v in find_inputs(str(root)) if v.id != 'bad']
    work = tmp_path / 'work'
    _run(inputs, boxes, work)
    a_json = work / 'a.json'
    stamp = os.stat(a_json).st_mtime_ns
    # a run killed while writing c: its marker is missing, its temporary file is left
    os.remove(work / 'c.meta.json')
    left = work / f'.tmp-{_dead_pid()}@{socket.gethostname()}~x.json'
    left.write_text('[')
    summary, pose = _run(inputs, boxes, work)
    assert {r.id: r.status for r in summary.results} == {'a': 'skipped', 'c': 'done',
                                                        'sub/b': 'skipped'}
    assert pose.calls == 2  # c's 4 frames in chunks of 2; nothing else was posed
    assert os.stat(a_json).st_mtime_ns == stamp
    assert not left.exists()
    assert summary.results[0].frames == 6  # a skipped video keeps its counts


def test_resume_refuses_results_of_other_settings(clips, tmp_path):
    root, boxes = clips
    inputs = [v for v in find_inputs(str(root)) if v.id == 'a']
    work = tmp_path / 'work'
    _run(inputs, boxes, work)
    ex = PoseExtractor(BoxPose(), boxes=read_boxes(boxes))
    other = fingerprint(__file__, None, boxes=boxes, det_score_thr=0.1)
    with pytest.raises(ExtractInputError, match='a.meta.json: a was extracted with another '
                                                 'settings; pass --overwrite'):
        run_extraction(inputs, ex, str(work), other, progress=False)
    s = run_extraction(inputs, ex, str(work), other, progress=False, overwrite=True)
    assert s.results[0].status == 'done'


def test_shards_then_a_full_run_extracts_nothing_twice(clips, tmp_path):
    root, boxes = clips
    inputs = [v for v in find_inputs(str(root)) if v.id != 'bad']
    work = tmp_path / 'work'
    done = []
    for i in range(2):
        s, _ = _run(_shard(inputs, i, 2), boxes, work, manifest_name=f'm{i}.json')
        done += [r.id for r in s.results if r.status == 'done']
    assert sorted(done) == ['a', 'c', 'sub/b']
    s, pose = _run(inputs, boxes, work)
    assert pose.calls == 0 and s.count('skipped') == 3


def _dead_pid():
    p = subprocess.Popen([sys.executable, '-c', 'pass'])
    p.wait()
    return p.pid


def _wait_for(path, timeout=20.0):
    t_end = time.monotonic() + timeout
    while not osp.exists(path):
        if time.monotonic() > t_end:
            raise TimeoutError(f'{path} never appeared')
        time.sleep(0.01)


def _shard_run(inputs, boxes, work, index, signals, out):
    """One shard in its own process; shard 0 pauses inside its first result write."""
    try:
        if index == 0:
            import lowlight_mm.fileio as fio
            real = fio.json.dump

            def slow_dump(obj, f, **kw):
                real(obj, f, **kw)
                if not osp.exists(signals + '/a_in_window'):
                    f.flush()  # the temporary is on disk, not yet renamed
                    open(signals + '/a_in_window', 'w').close()
                    _wait_for(signals + '/b_done')
            fio.json.dump = slow_dump
        else:
            _wait_for(signals + '/a_in_window')
        s, _ = _run(_shard(inputs, index, 2), boxes, work,
                    manifest_name=f'manifest.shard-{index}-of-2.json')
        out.put((index, {r.id: r.status for r in s.results}, ''))
    except BaseException as e:
        out.put((index, None, f'{type(e).__name__}: {e}'))
    finally:
        if index == 1:
            open(signals + '/b_done', 'w').close()


def test_concurrent_shards_on_one_work_dir_lose_nothing(clips, tmp_path):
    # Shard 1 starts (and cleans leftovers) while shard 0 holds a temporary file
    # in flight: a run may remove only what a dead writer left.
    import multiprocessing as mp
    root, boxes = clips
    inputs = [v for v in find_inputs(str(root)) if v.id != 'bad']
    work, signals = tmp_path / 'work', tmp_path / 'signals'
    signals.mkdir()
    ctx = mp.get_context('fork')
    out = ctx.Queue()
    procs = [ctx.Process(target=_shard_run, args=(inputs, boxes, str(work), i, str(signals),
                                                   out)) for i in (0, 1)]
    for p in procs:
        p.start()
    try:
        got = {i: (st, err) for i, st, err in (out.get(timeout=60) for _ in procs)}
    finally:
        for p in procs:
            p.join(timeout=10)
            if p.is_alive():
                p.kill()
                p.join()
    assert got[0][1] == '' and got[1][1] == '', got
    assert {**got[0][0], **got[1][0]} == {'a': 'done', 'c': 'done', 'sub/b': 'done'}
    # the same files as one sequential run, byte for byte where no timing is recorded
    ref = tmp_path / 'ref'
    _run(inputs, boxes, ref, manifest_name='manifest.shard-0-of-2.json')

    def files(d):
        return sorted(osp.relpath(osp.join(r, n), d) for r, _, ns in os.walk(d) for n in ns)
    assert [f for f in files(work) if '.tmp-' in f] == []
    results = [f for f in files(ref) if not f.endswith(('.meta.json', 'of-2.json'))]
    assert results == ['a.json', 'c.json', 'sub/b.json']
    assert set(results) <= set(files(work))
    for f in results:
        assert (work / f).read_bytes() == (ref / f).read_bytes(), f


@pytest.fixture
def damaged(tmp_path):
    """A 12-frame AVI cut to half its bytes, and an 8-frame folder with frame 3 unreadable."""
    import cv2
    root = tmp_path / 'damaged'
    recs = []
    vid = render_toy_frames([ToyActor('drink', (0.3, 0.4))], 12, seed=5)
    full = write_video(str(tmp_path / 'full.avi'), vid.frames)
    data = open(full, 'rb').read()
    root.mkdir()
    (root / 'cut.avi').write_bytes(data[:len(data) // 2])
    recs += boxes_records('cut', vid.boxes, score=0.9)
    vid = render_toy_frames([ToyActor('drink', (0.3, 0.4))], 8, seed=6)
    write_video(str(root / 'holes'), vid.frames)
    (root / 'holes' / '000003.jpg').write_bytes(b'not a jpeg')
    recs += boxes_records('holes', vid.boxes, score=0.9)
    boxes = tmp_path / 'boxes.json'
    boxes.write_text(json.dumps(recs))
    # Independently of the job: what OpenCV decodes of the cut file.
    cap = cv2.VideoCapture(str(root / 'cut.avi'))
    decoded = 0
    while cap.read()[0]:
        decoded += 1
    cap.release()
    assert 0 < decoded < 12
    return root, str(boxes), decoded


def test_a_cut_video_and_a_folder_with_a_bad_frame_are_flagged(damaged, tmp_path, capsys):
    from lowlight_mm.apis.extract import result_jobs
    from lowlight_mm.bridge.skeleton import convert_videos
    root, boxes, decoded = damaged
    inputs = find_inputs(str(root))
    work = tmp_path / 'work'
    summary, _ = _run(inputs, boxes, work)
    assert {r.id: r.status for r in summary.results} == {'cut': 'done', 'holes': 'done'}
    err = capsys.readouterr().err.splitlines()
    cut_path, holes_path = str(root / 'cut.avi'), str(root / 'holes')
    assert any(cut_path in ln and f'{decoded} of 12 frames' in ln for ln in err), err
    assert any(holes_path in ln and '7 of 8 frames' in ln for ln in err), err
    assert '2 incomplete' in summary.line()
    man = json.loads((work / 'manifest.json').read_text())['videos']
    assert man['cut']['incomplete'] == dict(decoded_frames=decoded, expected_frames=12)
    assert man['holes']['incomplete'] == dict(decoded_frames=7, expected_frames=8)
    anns, _, errors = convert_videos(result_jobs(summary, {}), progress=False)
    assert errors == []
    assert {a['frame_dir']: a['incomplete'] for a in anns} == {
        'cut': dict(decoded_frames=decoded, expected_frames=12),
        'holes': dict(decoded_frames=7, expected_frames=8)}
    # resumed: the markers keep the flag
    again, pose = _run(inputs, boxes, work)
    assert pose.calls == 0 and '2 incomplete' in again.line()
    assert json.loads((work / 'manifest.json').read_text())['videos']['cut']['incomplete']


def test_strict_makes_an_incomplete_clip_an_error(damaged, tmp_path):
    root, boxes, decoded = damaged
    inputs = [v for v in find_inputs(str(root)) if v.id == 'cut']
    work = tmp_path / 'work'
    summary, _ = _run(inputs, boxes, work, strict=True)
    r = summary.results[0]
    assert r.status == 'failed' and '\n' not in r.error
    assert str(root / 'cut.avi') in r.error and f'{decoded} of 12 frames' in r.error
    assert not (work / 'cut.json').exists() and not (work / 'cut.meta.json').exists()


def test_extraction_outputs_of_a_pkl_a_folder_and_a_shard():
    from lowlight_mm.apis.extract import extraction_outputs
    from lowlight_mm.apis.extract_inputs import ExtractInputError
    o = extraction_outputs('data/ann.pkl')
    assert (o.to_pkl, o.work_dir, o.out_pkl, o.manifest_name) == (
        True, 'data/ann_poses', 'data/ann.pkl', 'manifest.json')
    o = extraction_outputs('data/ann.pickle', 'w', shard=(1, 3))
    assert (o.to_pkl, o.work_dir, o.out_pkl, o.manifest_name) == (
        True, 'w', 'data/ann.shard-1-of-3.pkl', 'manifest.shard-1-of-3.json')
    o = extraction_outputs('results', shard=(0, 2))
    assert (o.to_pkl, o.work_dir, o.out_pkl, o.manifest_name) == (
        False, 'results', None, 'manifest.shard-0-of-2.json')
    with pytest.raises(ExtractInputError, match='--work-dir is for --out'):
        extraction_outputs('results', 'w')


def _extract_args(tmp_path, **over):
    """extract_poses.py's namespace: boxes, a pose config and checkpoint that exist."""
    import argparse
    for name in ('boxes.json', 'pose.py', 'pose.pth'):
        (tmp_path / name).write_text('{}')
    args = dict(boxes=str(tmp_path / 'boxes.json'), det_config=None, det_checkpoint=None,
                det_batch_size=1, pose_batch_size=64, chunk=32, num_person=2, max_persons=None,
                pose_config=str(tmp_path / 'pose.py'), pose_checkpoint=str(tmp_path / 'pose.pth'),
                labels=None, out=str(tmp_path / 'ann.pkl'), work_dir=None)
    args.update(over)
    return argparse.Namespace(**args)


@pytest.mark.parametrize('over, says', [
    (dict(det_config='mmdet::rtmdet/x.py'), 'give --boxes, or --det-config and --det-checkpoint'),
    (dict(boxes=None, det_config='mmdet::rtmdet/x.py'), '--det-config needs --det-checkpoint'),
    (dict(chunk=0), '--chunk must be >= 1, got 0'),
    (dict(max_persons=0), '--max-persons must be >= 1, got 0'),
    (dict(labels='no_labels.txt'), '--labels no_labels.txt: no such file'),
    (dict(boxes=None, det_config='det.py', det_checkpoint='pose.pth'),
     '--det-config det.py: no such file'),
])
def test_extract_poses_check_args_refuses_by_option(tmp_path, over, says):
    from lowlight_mm.apis.extract_job import check_args
    from lowlight_mm.utils.cli import CLIError
    args = _extract_args(tmp_path, **over)
    if args.det_checkpoint:
        args.det_checkpoint = str(tmp_path / args.det_checkpoint)
    with pytest.raises(CLIError) as e:
        check_args(args)
    assert str(e.value) == says


def test_extract_poses_check_args_checks_the_pkl_and_its_work_dir(tmp_path):
    from lowlight_mm.apis.extract_job import check_args
    from lowlight_mm.utils.cli import CLIError
    check_args(_extract_args(tmp_path))  # all good: nothing raised, nothing made
    assert not (tmp_path / 'ann_poses').exists() and not (tmp_path / 'ann.pkl').exists()
    (tmp_path / 'a_file').write_text('')
    for out, work_dir, names in ((str(tmp_path / 'a_file' / 'x.pkl'), None, '--out'),
                                 (str(tmp_path / 'ann.pkl'), str(tmp_path / 'a_file' / 'w'),
                                  '--work-dir'),
                                 (str(tmp_path / 'a_file' / 'results'), None, '--out')):
        with pytest.raises(CLIError) as e:
            check_args(_extract_args(tmp_path, out=out, work_dir=work_dir))
        assert str(e.value).startswith(names), (out, work_dir, str(e.value))
