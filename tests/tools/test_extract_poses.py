"""extract_poses.py end to end: toy videos written with OpenCV, random-weight models."""
import json
import os.path as osp
import pickle

import cv2
import numpy as np
import pytest

from helpers import ZOO_M_B, load_tool
from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video
from toy_models import TOY_POSE_CONFIG, save_random_pose_checkpoint, save_random_rtmdet_checkpoint


@pytest.fixture(scope='module')
def tool():
    return load_tool('dataset_converters/extract_poses.py')


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp('extract')
    clips = root / 'clips'
    a = write_toy_video(str(clips / 'a.avi'), [ToyActor('drink', (0.5, 0.5))], 5, seed=1)
    b = write_toy_video(str(clips / 'b.mp4'), [ToyActor('jump', (0.25, 0.3)),
                                               ToyActor('sit down', (0.75, 0.7))], 4, seed=2)
    (clips / 'bad.mp4').write_bytes(b'\x00not a video' * 40)
    boxes = root / 'boxes.json'
    boxes.write_text(json.dumps(boxes_records('a', a.boxes) + boxes_records('b', b.boxes)))
    labels = root / 'labels.txt'
    labels.write_text('a 3\nb 1\nbad 0\n')
    ckpt = save_random_pose_checkpoint(root / 'pose.pth')
    return dict(root=root, clips=str(clips), boxes=str(boxes), labels=str(labels),
                ckpt=ckpt, truth=dict(a=a, b=b))


def _args(world, out, *extra, src=None):
    return [src or world['clips'], '--boxes', world['boxes'], '--pose-config', TOY_POSE_CONFIG,
            '--pose-checkpoint', world['ckpt'], '--out', str(out), '--no-progress', *extra]


def _load(p):
    with open(p, 'rb') as f:
        return pickle.load(f)


def _reference_poses(world, path, boxes_xywh):
    """mmpose's inference_topdown on frames decoded here: the independent path."""
    import lowlight_mm  # noqa: F401
    from mmpose.apis import inference_topdown, init_model
    model = init_model(TOY_POSE_CONFIG, world['ckpt'], device='cpu')
    cap = cv2.VideoCapture(path)
    out = []
    for t in range(boxes_xywh.shape[1]):
        ok, img = cap.read()
        assert ok
        res = inference_topdown(model, img, boxes_xywh[:, t], bbox_format='xywh')
        out.append((np.concatenate([r.pred_instances.keypoints for r in res]),
                    np.concatenate([r.pred_instances.keypoint_scores for r in res])))
    cap.release()
    return out


def test_boxes_to_pkl_with_a_corrupt_video(tool, world, capsys):
    out = world['root'] / 'ann.pkl'
    rc = tool.main(_args(world, out, '--labels', world['labels']))
    err = capsys.readouterr().err
    assert rc == 3  # partial: bad.mp4 failed, the others were written
    bad_lines = [ln for ln in err.splitlines() if 'bad.mp4' in ln]
    assert bad_lines and all('cannot' in ln for ln in bad_lines)
    data = _load(out)
    anns = {a['frame_dir']: a for a in data['annotations']}
    assert data['split'] == {'test': ['a', 'b']}
    assert (anns['a']['label'], anns['b']['label']) == (3, 1)
    assert anns['a']['img_shape'] == anns['a']['original_shape'] == (240, 320)
    assert (anns['a']['total_frames'], anns['b']['total_frames']) == (5, 4)
    assert anns['a']['keypoint'].shape == (1, 5, 17, 2)
    assert anns['b']['keypoint'].shape == (2, 4, 17, 2)
    ref = _reference_poses(world, osp.join(world['clips'], 'a.avi'), world['truth']['a'].boxes)
    for t, (kp, sc) in enumerate(ref):
        np.testing.assert_allclose(anns['a']['keypoint'][0, t], kp[0], atol=1e-3)
        np.testing.assert_allclose(anns['a']['keypoint_score'][0, t], sc[0], atol=1e-5)
    # two people: the same poses, in whatever order the tracker ranked them
    ref = _reference_poses(world, osp.join(world['clips'], 'b.mp4'), world['truth']['b'].boxes)
    for t, (kp, _) in enumerate(ref):
        got = anns['b']['keypoint'][:, t]
        d = np.abs(got[:, None] - kp[None]).max((2, 3))    # (M, P)
        assert d.min(1).max() < 1e-3 and sorted(d.argmin(1)) == [0, 1]

    # A second run with other bridge options reuses the poses (resume) and scales them.
    out2 = world['root'] / 'ann_half.pkl'
    thr = float(np.median(anns['a']['keypoint_score']))  # drops about half the joints
    rc = tool.main(_args(world, out2, '--labels', world['labels'], '--short-side', '120',
                         '--score-thr', str(thr), '--work-dir', str(world['root'] / 'ann_poses')))
    text = capsys.readouterr().out
    assert rc == 3 and '0 extracted, 2 already done, 1 failed' in text
    half = {a['frame_dir']: a for a in _load(out2)['annotations']}
    assert half['a']['img_shape'] == (120, 160)
    kept = anns['a']['keypoint_score'] >= np.float32(thr)
    assert 0 < kept.sum() < kept.size
    np.testing.assert_allclose(half['a']['keypoint'],
                               np.where(kept[..., None], anns['a']['keypoint'] * 0.5, 0),
                               rtol=1e-6)
    np.testing.assert_array_equal(half['a']['keypoint_score'],
                                  np.where(kept, anns['a']['keypoint_score'], 0))


def test_alphapose_folder_output_and_missing_label(tool, world, tmp_path, capsys):
    labels = tmp_path / 'l.json'
    labels.write_text(json.dumps({'b': 2}))
    out = tmp_path / 'results'
    src = tmp_path / 'only'
    src.mkdir()
    for n in ('a.avi', 'b.mp4'):
        (src / n).symlink_to(osp.join(world['clips'], n))
    rc = tool.main(_args(world, out, '--labels', str(labels), src=str(src)))
    captured = capsys.readouterr()
    assert rc == 3 and "video 'a' is not in --labels" in captured.err
    from lowlight_mm.bridge.readers import read_alphapose
    det = read_alphapose(str(out / 'b.json'))
    assert len(det) == 8 and sorted(set(det.frame.tolist())) == [0, 1, 2, 3]
    np.testing.assert_allclose(det.box_scores, 1.0, atol=1e-5)  # the file's scores
    assert not (out / 'a.json').exists()
    assert json.loads((out / 'manifest.json').read_text())['videos']['b']['persons'] == 8


def test_arid_list_shards_then_merge(tool, world, tmp_path, capsys):
    vids = tmp_path / 'ARID'
    recs = []
    for cls, clip, act in (('Drink', 'Drink_1_1', 'drink'), ('Jump', 'Jump_1_2', 'jump'),
                           ('Pour', 'Pour_1_1', 'drink')):
        v = write_toy_video(str(vids / cls / f'{clip}.avi'), [ToyActor(act)], 3, seed=5)
        recs += boxes_records(f'{cls}/{clip}', v.boxes)
    boxes = tmp_path / 'boxes.json'
    boxes.write_text(json.dumps(recs))
    lst = tmp_path / 'split1_test.txt'
    lst.write_text('0\t0\tDrink/Drink_1_1.avi\n1\t1\tJump/Jump_1_2.avi\n2\t3\tPour/Pour_1_1.avi\n')
    out = tmp_path / 'arid.pkl'
    args = [str(lst), '--video-root', str(vids), '--boxes', str(boxes), '--pose-config',
            TOY_POSE_CONFIG, '--pose-checkpoint', world['ckpt'], '--out', str(out),
            '--no-progress']
    for i in range(2):
        assert tool.main(args + ['--shard', f'{i}/2']) == 0
    parts = [_load(tmp_path / f'arid.shard-{i}-of-2.pkl') for i in range(2)]
    assert sorted(a['frame_dir'] for p in parts for a in p['annotations']) == \
        ['Drink/Drink_1_1', 'Jump/Jump_1_2']  # Pour is not an ARID-5 class
    capsys.readouterr()
    assert tool.main(args) == 0
    assert '0 extracted, 2 already done' in capsys.readouterr().out
    data = _load(out)
    # ARID-5 clips carry their ARID-5 labels (drink 0, jump 1), split test1
    assert {a['frame_dir']: a['label'] for a in data['annotations']} == \
        {'Drink/Drink_1_1': 0, 'Jump/Jump_1_2': 1}
    assert list(data['split']) == ['test1']


def test_detector_path_counts_match_mmdet(tool, world, tmp_path):
    import lowlight_mm  # noqa: F401
    from mmdet.apis import inference_detector, init_detector
    ckpt = save_random_rtmdet_checkpoint(tmp_path / 'det.pth')
    cfg = tmp_path / 'rtmdet_tiny_test.py'
    # An ordinary user config on top of mmdet's: few boxes keep the pose step short.
    cfg.write_text("_base_ = 'mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py'\n"
                   "model = dict(backbone=dict(init_cfg=None), test_cfg=dict(max_per_img=4))\n")
    out = tmp_path / 'res'
    video = osp.join(world['clips'], 'a.avi')
    rc = tool.main([video, '--det-config', str(cfg), '--det-checkpoint', ckpt,
                    '--det-score-thr', '0.3', '--det-batch-size', '2', '--pose-config',
                    TOY_POSE_CONFIG, '--pose-checkpoint', world['ckpt'], '--out', str(out),
                    '--no-progress'])
    assert rc == 0
    from lowlight_mm.bridge.readers import read_alphapose
    det = read_alphapose(str(out / 'a.json'))
    model = init_detector(str(cfg), ckpt, device='cpu')
    cap = cv2.VideoCapture(video)
    counts = []
    for _ in range(5):
        ok, img = cap.read()
        inst = inference_detector(model, img).pred_instances.cpu().numpy()
        counts.append(int(((inst.labels == 0) & (inst.scores >= 0.3)).sum()))
    assert sum(counts) > 0
    assert np.bincount(det.frame, minlength=5).tolist() == counts


def test_bad_usage_is_one_line_and_exit_2(tool, world, tmp_path, capsys):
    assert tool.main([world['clips'], '--pose-config', TOY_POSE_CONFIG, '--pose-checkpoint',
                      world['ckpt'], '--out', str(tmp_path / 'x.pkl')]) == 2
    assert 'give --boxes, or --det-config' in capsys.readouterr().err
    other = tmp_path / 'other.json'
    other.write_text(json.dumps([{'video': 'zzz', 'frame': 0, 'bbox': [0, 0, 5, 5]}]))
    rc = tool.main([world['clips'], '--boxes', str(other), '--pose-config', TOY_POSE_CONFIG,
                    '--pose-checkpoint', world['ckpt'], '--out', str(tmp_path / 'x.pkl')])
    err = capsys.readouterr().err
    assert rc == 2 and 'names none of the 3 input videos' in err and len(err.splitlines()) == 1


def test_onnxruntime_backend_gives_mmposes_poses(tool, world, tmp_path, capsys):
    out = tmp_path / 'ann.pkl'
    src = osp.join(world['clips'], 'a.avi')
    rc = tool.main(_args(world, out, '--label', '3', '--backend', 'onnxruntime', src=src))
    assert rc == 0
    assert 'pose lean numpy, onnxruntime' in capsys.readouterr().out
    ann = _load(out)['annotations'][0]
    ref = _reference_poses(world, src, world['truth']['a'].boxes)
    for t, (kp, sc) in enumerate(ref):
        assert np.abs(ann['keypoint'][0, t] - kp[0]).max() < 0.05
        np.testing.assert_allclose(ann['keypoint_score'][0, t], sc[0], atol=1e-4)


def test_strict_fails_a_cut_video(tool, world, tmp_path, capsys):
    from lowlight_mm.testing.videos import render_toy_frames, write_video
    vid = render_toy_frames([ToyActor('drink', (0.3, 0.4))], 12, seed=5)
    data = open(write_video(str(tmp_path / 'full.avi'), vid.frames), 'rb').read()
    cut = tmp_path / 'clips' / 'cut.avi'
    cut.parent.mkdir()
    cut.write_bytes(data[:len(data) // 2])
    boxes = tmp_path / 'boxes.json'
    boxes.write_text(json.dumps(boxes_records('cut', vid.boxes)))
    args = [str(cut), '--boxes', str(boxes), '--pose-config', TOY_POSE_CONFIG,
            '--pose-checkpoint', world['ckpt'], '--label', '0', '--no-progress']
    assert tool.main(args + ['--out', str(tmp_path / 'kept.pkl')]) == 0
    assert 'cut.avi' in capsys.readouterr().err  # kept, with a warning naming it
    # the only clip fails: nothing written, exit 2 (3 when others were written)
    assert tool.main(args + ['--out', str(tmp_path / 'strict.pkl'), '--strict']) == 2
    assert 'of 12 frames' in capsys.readouterr().err
    assert not (tmp_path / 'strict.pkl').exists()


def test_boxes_of_videos_no_input_matches_are_counted_and_named(tool, world, tmp_path, capsys):
    # before: records for 'b' and 'ghost' were dropped without a word once 'a' matched
    t = world['truth']
    ghost = [dict(video='ghost', frame=f, bbox=[1.0, 2.0, 30.0, 60.0], score=0.9,
                  category_id=1) for f in range(3)]
    weak = [dict(ghost[0], video='weak', score=0.1)]  # below --det-score-thr: not kept
    recs = boxes_records('a', t['a'].boxes) + boxes_records('b', t['b'].boxes) + ghost + weak
    boxes = tmp_path / 'boxes.json'
    boxes.write_text(json.dumps(recs))
    n_b = len(boxes_records('b', t['b'].boxes))
    out = tmp_path / 'a.pkl'
    args = _args(world, out, src=osp.join(world['clips'], 'a.avi'))
    args[args.index('--boxes') + 1] = str(boxes)
    assert tool.main(args) == 0
    notes = [ln for ln in capsys.readouterr().err.splitlines() if 'match no input' in ln]
    assert notes == [f'note: --boxes {boxes}: 2 video id(s) match no input, their '
                     f'{n_b + 3} box(es) unused: \'b\', \'ghost\'']


def test_a_shard_does_not_call_the_other_shards_boxes_unmatched(tool, world, tmp_path, capsys):
    out = tmp_path / 'x.pkl'
    assert tool.main(_args(world, out, '--shard', '0/2')) in (0, 3)  # bad.mp4 may be here
    assert 'match no input' not in capsys.readouterr().err


@pytest.mark.parametrize('bad', ['NaN', 'Infinity'])
def test_a_non_finite_box_is_refused_naming_the_record(tool, world, tmp_path, capsys, bad):
    recs = json.dumps(boxes_records('a', world['truth']['a'].boxes)[:2])
    i = recs.index('"bbox": [') + len('"bbox": [')
    boxes = tmp_path / 'nan.json'
    boxes.write_text(recs[:i] + bad + ', ' + recs[i:].split(', ', 1)[1])  # record 0's x
    args = _args(world, tmp_path / 'x.pkl')
    args[args.index('--boxes') + 1] = str(boxes)
    assert tool.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{boxes}: record 0, field 'bbox'" in err[0] and 'finite' in err[0]


def test_int8_backend_poses_stay_near_mmposes_float_ones(tool, world, tmp_path, capsys):
    """--backend onnxruntime-int8 with the zoo's M_b: the quantised graph the export tool writes."""
    import lowlight_mm  # noqa: F401
    from mmpose.apis import inference_topdown, init_model
    config, ckpt = ZOO_M_B
    int8 = str(tmp_path / 'pose_int8.onnx')
    assert load_tool('deployment/export_onnx.py').main(
        ['pose', config, ckpt, int8, '--int8', '--calib-images', '8']) == 0
    src, out = osp.join(world['clips'], 'a.avi'), tmp_path / 'ann.pkl'
    args = [src, '--boxes', world['boxes'], '--pose-config', config, '--pose-checkpoint', ckpt,
            '--out', str(out), '--no-progress', '--label', '3',
            '--backend', 'onnxruntime-int8', '--pose-onnx', int8]
    assert tool.main(args) == 0
    assert 'pose lean numpy, onnxruntime-int8' in capsys.readouterr().out
    ann = _load(out)['annotations'][0]
    model = init_model(config, ckpt, device='cpu')  # the config's flip test, as extraction
    cap, boxes = cv2.VideoCapture(src), world['truth']['a'].boxes
    err, conf = [], []
    for t in range(boxes.shape[1]):
        ok, img = cap.read()
        assert ok
        ref = inference_topdown(model, img, boxes[:, t], bbox_format='xywh')[0].pred_instances
        err.append(np.linalg.norm(ann['keypoint'][0, t] - ref.keypoints[0], axis=-1))
        conf.append(ref.keypoint_scores[0] > 0.5)
    err, conf = np.concatenate(err), np.concatenate(conf)
    height = float(np.median(boxes[0, :, 3]))
    # confident joints move by a small part of the person's height under INT8, and do move
    assert conf.sum() >= 5 and np.median(err[conf]) < 0.02 * height and err.max() > 0
