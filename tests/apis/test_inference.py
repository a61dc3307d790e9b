"""Frames, the batched detector and the batched pose model against mmdet's and mmpose's own APIs."""
import numpy as np
import pytest

from lowlight_mm.apis.inference import (FrameSourceError, chunked, iter_frames,
                                        list_frame_files, prefetched, resolve_config)
from lowlight_mm.testing.videos import ToyActor, render_toy_frames, write_video
from toy_models import (rtmdet_tiny_config, save_random_pose_checkpoint,
                        save_random_rtmdet_checkpoint, TOY_POSE_CONFIG)


@pytest.fixture(scope='module')
def toy():
    return render_toy_frames([ToyActor('drink', (0.25, 0.3)), ToyActor('jump', (0.75, 0.7))],
                             num_frames=6, seed=3)


@pytest.fixture(scope='module')
def pose(tmp_path_factory):
    from lowlight_mm.apis.inference import BatchTopdownPose
    ckpt = save_random_pose_checkpoint(tmp_path_factory.mktemp('pose') / 'pose.pth')
    return BatchTopdownPose(TOY_POSE_CONFIG, ckpt, batch_size=3)


@pytest.fixture(scope='module')
def rtmdet_ckpt(tmp_path_factory):
    return save_random_rtmdet_checkpoint(tmp_path_factory.mktemp('det') / 'rtmdet.pth')


# ---------------------------------------------------------------------------
# frames
# ---------------------------------------------------------------------------
def test_video_roundtrip_keeps_count_order_and_size(tmp_path, toy):
    path = write_video(str(tmp_path / 'v.avi'), toy.frames, fps=25)
    frames = list(iter_frames(path))
    assert [f.index for f in frames] == list(range(len(toy.frames)))
    assert frames[0].image.shape == toy.frames[0].shape
    # MJPG is lossy: the decoded frame is close to, not equal to, the rendered one,
    # and each frame is nearer its own source than the next one.
    err = [np.abs(f.image.astype(int) - s.astype(int)).mean() for f, s in zip(frames, toy.frames)]
    assert max(err) < 6
    np.testing.assert_allclose([f.time for f in frames], np.arange(len(frames)) / 25, atol=1e-3)


def test_folder_is_read_in_numeric_order(tmp_path, toy):
    import cv2
    for i in (10, 2, 1):  # not zero-padded: 'f10' sorts after 'f2'
        cv2.imwrite(str(tmp_path / f'f{i}.png'), toy.frames[i % 6])
    assert [p.rsplit('/', 1)[-1] for p in list_frame_files(str(tmp_path))] == \
        ['f1.png', 'f2.png', 'f10.png']
    frames = list(iter_frames(str(tmp_path)))
    np.testing.assert_array_equal(frames[2].image, toy.frames[10 % 6])  # png: lossless


def test_corrupt_and_empty_sources_name_themselves(tmp_path):
    bad = tmp_path / 'bad.mp4'
    bad.write_bytes(b'not a video' * 10)
    with pytest.raises(FrameSourceError, match='bad.mp4'):
        list(iter_frames(str(bad)))
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(FrameSourceError, match='no image files'):
        list(iter_frames(str(empty)))
    (empty / 'x.jpg').write_bytes(b'broken')
    with pytest.raises(FrameSourceError, match='x.jpg'):
        list(iter_frames(str(empty)))
    with pytest.raises(FrameSourceError, match='frame 1'):
        list(iter_frames([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4))]))


def test_array_iterator_skips_bad_frames_when_asked():
    frames = [np.zeros((4, 4, 3), np.uint8), None, np.ones((4, 4, 3), np.uint8)]
    got = list(iter_frames(frames, on_bad='skip'))
    assert [f.index for f in got] == [0, 2]


def test_prefetched_video_frames_equal_a_plain_opencv_loop(tmp_path, toy):
    """Decoding ahead in a thread gives the frames, in order, with the times, a hand-written
    cv2 loop reads."""
    import cv2
    path = write_video(str(tmp_path / 'v.avi'), toy.frames, fps=25)
    cap = cv2.VideoCapture(path)
    want = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        want.append((img, cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0))
    cap.release()
    for depth in (1, 2, 5):
        got = list(iter_frames(path, prefetch=depth))
        assert [f.index for f in got] == list(range(len(want)))
        for f, (img, t) in zip(got, want):
            np.testing.assert_array_equal(f.image, img)
            assert f.time == pytest.approx(t if t > 0 else f.index / 25)
    bad = tmp_path / 'bad.mp4'
    bad.write_bytes(b'not a video' * 10)
    with pytest.raises(FrameSourceError, match='bad.mp4'):
        list(iter_frames(str(bad), prefetch=2))
    with pytest.raises(ValueError, match='depth'):
        list(prefetched(range(3), 0))


def test_prefetched_runs_ahead_in_another_thread_and_stops_when_closed():
    import threading
    import time
    made, closed = [], []

    def source():
        try:
            for i in range(100):
                made.append((i, threading.get_ident()))
                yield i
                if i == 6:
                    raise RuntimeError('frame 7 is broken')
        finally:
            closed.append(True)

    it = prefetched(source(), depth=2)
    assert next(it) == 0
    deadline = time.monotonic() + 5
    while len(made) < 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)
    # item 0 handed over, 1 and 2 queued, 3 made and waiting for room: no further
    assert [i for i, _ in made] == [0, 1, 2, 3]
    assert threading.get_ident() not in {t for _, t in made}
    it.close()  # stops the thread, which closes the source
    assert closed == [True]
    assert len(made) == 4
    # an error of the source comes out at the item it broke, after the ones before it
    got = []
    with pytest.raises(RuntimeError, match='frame 7'):
        for x in prefetched(source(), depth=3):
            got.append(x)
    assert got == list(range(7))


def test_chunked():
    assert list(chunked(range(7), 3)) == [[0, 1, 2], [3, 4, 5], [6]]


def test_resolve_config_finds_package_configs():
    assert resolve_config('mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py').endswith(
        'mmdet/.mim/configs/rtmdet/rtmdet_tiny_8xb32-300e_coco.py')
    from lowlight_mm.utils.cli import InputError
    with pytest.raises(InputError, match='ships no config'):
        resolve_config('mmdet::nope/none.py')


# ---------------------------------------------------------------------------
# pose: batched across frames == mmpose's inference_topdown per frame, on the
# zoo's trained M_b, whose joints sit on the rendered figure's (a random model's
# all sit at the box centre, so comparing them would check the centre only)
# ---------------------------------------------------------------------------
@pytest.fixture(scope='module')
def zoo_pose_model():
    from mmpose.apis import init_model
    from helpers import ZOO_M_B
    return init_model(*ZOO_M_B, device='cpu')


def _toy_boxes(toy):
    xywh = toy.boxes.transpose(1, 0, 2)                    # (T, P, 4)
    xyxy = np.concatenate([xywh[..., :2], xywh[..., :2] + xywh[..., 2:]], -1)
    boxes = [np.concatenate([b, np.full((len(b), 1), 0.9, np.float32)], 1) for b in xyxy]
    boxes[3] = boxes[3][:1]                                 # frames with 1 and 0 persons
    boxes[4] = boxes[4][:0]
    return boxes


@pytest.mark.parametrize('flip', [False, True], ids=['flip-off', 'flip-on'])
@pytest.mark.parametrize('lean', [True, False], ids=['lean', 'mmpose-pipeline'])
def test_batched_pose_equals_inference_topdown(zoo_pose_model, toy, lean, flip):
    """BatchTopdownPose, on its lean numpy path and on mmpose's pipeline, against
    mmpose's ``inference_topdown`` per frame, with the flip test off and on.

    Tolerance: the lean path warps with the same ``cv2.warpAffine`` matrix and runs
    the same torch network, so what differs is float32 rounding in the numpy
    normalisation and decoding: measured <= 5e-5 px (mmpose's own pipeline,
    batched differently: <= 1.4e-5 px) and <= 1.2e-7 in score. 1e-3 px is 20x that,
    and about 1/800 of this model's own error against the rendered joints (~0.8 px
    median): a wrong affine (a pixel of shift), a flip without the left/right swap
    or without mmpose's shift_coords, or persons handed back to the wrong box all
    move joints by a pixel or more.
    """
    from mmpose.apis import inference_topdown
    from lowlight_mm.apis.inference import BatchTopdownPose
    pose = BatchTopdownPose(zoo_pose_model, batch_size=3, lean=lean, flip_test=flip)
    assert pose.path == (f"{'lean numpy' if lean else 'mmpose pipeline'}, torch, "
                         f"flip {'on' if flip else 'off'}")
    boxes = _toy_boxes(toy)
    # batch_size 3 with 2 persons a frame: batches straddle frames
    preds = pose(toy.frames, boxes)
    assert [len(p) for p in preds] == [2, 2, 2, 1, 0, 2]
    for t, (img, b, p) in enumerate(zip(toy.frames, boxes, preds)):
        if not len(b):
            assert p.keypoints.shape == (0, 17, 2)
            continue
        ref = inference_topdown(pose.model, img, b[:, :4], bbox_format='xyxy')
        kp = np.concatenate([r.pred_instances.keypoints for r in ref])
        sc = np.concatenate([r.pred_instances.keypoint_scores for r in ref])
        # the reference itself is a trained model's: joints on the rendered figure's
        # and spread over the person, not at the box centre
        height = (b[:, 3] - b[:, 1])[:, None]
        truth = toy.keypoints[:len(b), t]
        assert np.median(np.linalg.norm(kp - truth, axis=-1) / height) < 0.03
        assert (kp.std(1).mean(-1) > 0.15 * height[:, 0]).all()
        np.testing.assert_allclose(p.keypoints, kp, rtol=0, atol=1e-3)
        np.testing.assert_allclose(p.keypoint_scores, sc, rtol=0, atol=1e-5)
        np.testing.assert_array_equal(p.bboxes, b[:, :4])
        np.testing.assert_array_equal(p.bbox_scores, b[:, 4])


def test_pose_rejects_mismatched_inputs(pose, toy):
    with pytest.raises(ValueError, match='2 images but 1'):
        pose(toy.frames[:2], [np.zeros((0, 5))])


# ---------------------------------------------------------------------------
# detector: a real mmdet architecture (RTMDet-tiny) at random weights
# ---------------------------------------------------------------------------
def test_batched_detector_equals_inference_detector(rtmdet_ckpt, toy, pose):
    from mmdet.apis import inference_detector
    from lowlight_mm.apis.inference import PersonDetector
    cfg = rtmdet_tiny_config()
    cfg.model.test_cfg.max_per_img = 10  # keeps the pose step of the test short
    det = PersonDetector(cfg, rtmdet_ckpt, score_thr=0.3, batch_size=2)
    # the model's own config keeps its file loader (inference_detector on paths needs it)
    assert det.model.cfg.test_dataloader.dataset.pipeline[0].type == 'LoadImageFromFile'
    frames = toy.frames[:3]
    got = det(frames)
    total = 0
    for img, boxes in zip(frames, got):
        inst = inference_detector(det.model, img).pred_instances.cpu().numpy()
        w = inst.bboxes[:, 2] - inst.bboxes[:, 0]
        h = inst.bboxes[:, 3] - inst.bboxes[:, 1]
        keep = (inst.labels == 0) & (inst.scores >= 0.3) & (w >= 1) & (h >= 1)
        ref = np.concatenate([inst.bboxes[keep], inst.scores[keep, None]], 1)
        ref = ref[np.argsort(-ref[:, 4], kind='stable')]
        assert boxes.shape == ref.shape and boxes.shape[1] == 5
        np.testing.assert_allclose(boxes, ref, rtol=1e-4, atol=1e-2)
        total += len(boxes)
    assert total > 0  # the biases set in the fixture make it find boxes
    # and what it finds goes through the pose model, one pose per box
    preds = pose(frames, got)
    assert [len(p) for p in preds] == [len(b) for b in got]
    for p, b in zip(preds, got):
        np.testing.assert_array_equal(p.bboxes, b[:, :4])


def test_building_models_leaves_the_callers_config(rtmdet_ckpt, tmp_path):
    """mmdet's and mmpose's init functions merge cfg_options into a Config they are given;
    the caller's Config must be as it was, and the options still apply to the model."""
    import copy
    from mmengine.config import Config
    from lowlight_mm.apis.inference import BatchTopdownPose, PersonDetector
    det_cfg = rtmdet_tiny_config()
    pose_cfg = Config.fromfile(TOY_POSE_CONFIG)
    det_before, pose_before = copy.deepcopy(det_cfg.to_dict()), copy.deepcopy(pose_cfg.to_dict())
    assert det_before['model']['test_cfg']['max_per_img'] != 7  # what the options edit
    assert pose_before['model']['test_cfg'].get('flip_test') is not False
    det = PersonDetector(det_cfg, rtmdet_ckpt, cfg_options={'model.test_cfg.max_per_img': 7})
    pose = BatchTopdownPose(pose_cfg, save_random_pose_checkpoint(tmp_path / 'p.pth'),
                            cfg_options={'model.test_cfg.flip_test': False})
    assert det_cfg.to_dict() == det_before
    assert pose_cfg.to_dict() == pose_before
    assert det.model.cfg.model.test_cfg.max_per_img == 7
    assert pose.model.cfg.model.test_cfg.flip_test is False
