"""apis/stream_setup.py: the model options both online tools share (video_actions.py,
social_node.py), each error naming the option as the tool spells it."""
import importlib.util
from types import SimpleNamespace

import pytest

from helpers import ZOO_STGCN
from lowlight_mm.apis.stream_setup import (check_model_options, class_names, cli_flag,
                                           keypoint_threshold, param_name, resolve_backend)
from lowlight_mm.utils.cli import CLIError


def test_toy_labels_are_the_zoo_stgcn_classes_in_its_order():
    """'toy' names the scores in the order the zoo ST-GCN was trained on: its checkpoint's
    meta['dataset_meta']['classes'], read here with torch."""
    import torch
    meta = torch.load(ZOO_STGCN[1], map_location='cpu', weights_only=False)['meta']
    assert class_names('toy', 5) == (list(meta['dataset_meta']['classes']), None)
    assert class_names('toy', 5)[0] == ['drink', 'jump', 'pickup', 'sit down', 'stand up']


def test_labels_arid5_with_a_head_already_cut_to_arid5():
    """The ARID-5 config's head gives 5 scores: --labels arid5 names them, picks no subset."""
    assert class_names('arid5', 5) == (['drink', 'jump', 'pickup', 'sit down', 'stand up'],
                                       None)
    names, subset = class_names('arid5', 60)
    assert subset == [0, 26, 5, 7, 8] and len(names) == 5
    with pytest.raises(CLIError, match='^--labels arid5 needs .* this one gives 7$'):
        class_names('arid5', 7)
    with pytest.raises(CLIError, match='^labels arid5 needs .* this one gives 7$'):
        class_names('arid5', 7, param_name)


def test_labels_file_none_and_unreadable(tmp_path):
    (tmp_path / 'names.txt').write_text('walk\n\n run \n')
    assert class_names(str(tmp_path / 'names.txt'), 2) == (['walk', 'run'], None)
    assert class_names(None, 5) == class_names('', 5) == (None, None)
    with pytest.raises(CLIError, match=r'^labels \S*none.txt: cannot read: '):
        class_names(str(tmp_path / 'none.txt'), 5, param_name)


def test_keypoint_threshold(tmp_path):
    (tmp_path / 't.json').write_text('{}')
    assert keypoint_threshold(None) is None and keypoint_threshold('') is None
    assert keypoint_threshold('0.25') == 0.25
    assert keypoint_threshold(str(tmp_path / 't.json')) == str(tmp_path / 't.json')
    with pytest.raises(CLIError, match='^--thresholds x: neither a number nor a file$'):
        keypoint_threshold('x')
    with pytest.raises(CLIError, match='^thresholds x: neither a number nor a file$'):
        keypoint_threshold('x', param_name)


def _opts(**kw):
    base = dict(det_config=None, det_checkpoint=None, boxes=None, pose_checkpoint=None,
                action_config=None, action_checkpoint=None)
    return SimpleNamespace(**{**base, **kw})


@pytest.mark.parametrize('flag,det,pair,missing', [
    (cli_flag, 'give --det-config/--det-checkpoint or --boxes',
     '--action-config and --action-checkpoint go together', '--pose-checkpoint '),
    (param_name, 'give det_config/det_checkpoint or boxes',
     'action_config and action_checkpoint go together', 'pose_checkpoint ')])
def test_check_model_options_names_the_option_as_the_tool_spells_it(tmp_path, flag, det, pair,
                                                                    missing):
    (tmp_path / 'b.json').write_text('[]')
    boxes = str(tmp_path / 'b.json')
    with pytest.raises(CLIError, match=f'^{det}$'):
        check_model_options(_opts(), flag)
    with pytest.raises(CLIError, match=f'^{det}$'):
        check_model_options(_opts(det_config='d.py', boxes=boxes), flag)
    with pytest.raises(CLIError, match=f'^{pair}$'):
        check_model_options(_opts(boxes=boxes, action_config='a.py'), flag)
    gone = str(tmp_path / 'p.pth')
    with pytest.raises(CLIError, match=f'^{missing}{gone}: no such file$'):
        check_model_options(_opts(boxes=boxes, pose_checkpoint=gone), flag)
    check_model_options(_opts(boxes=boxes), flag)  # complete: no error


def test_resolve_backend():
    have_ort = importlib.util.find_spec('onnxruntime') is not None
    assert resolve_backend('auto') == ('onnxruntime' if have_ort else 'torch')
    assert resolve_backend('torch') == 'torch'
    assert resolve_backend('onnxruntime-int8') == 'onnxruntime-int8'


def test_video_id_and_schedule_rules():
    """The two rules both online tools build by: the video id of boxes (given, else the
    source's stem; a live source needs it) and the schedule (boxes: every frame, no merge;
    a detector: det_every, merge_iou only when set)."""
    from lowlight_mm.apis.stream_setup import schedule_of, video_id_of

    def o(**kw):
        return SimpleNamespace(**{**dict(boxes='b.json', video_id='', det_every=5), **kw})
    assert video_id_of(o(), 'runs/clip_003.mp4') == 'clip_003'
    assert video_id_of(o(), 'frames/clip/') == 'clip' == video_id_of(o(), 'bags/clip.mcap')
    assert video_id_of(o(), '0') == '0'   # a camera index, as written
    assert video_id_of(o(video_id='x'), 'clip.mp4') == 'x' == video_id_of(o(video_id='x'), None)
    assert video_id_of(o(boxes=None), 'clip.mp4') is None
    with pytest.raises(CLIError, match='^--boxes on a live source needs --video-id'):
        video_id_of(o(), None)
    assert schedule_of(o()) == dict(det_every=1, merge_iou=None)
    assert schedule_of(o(boxes=None)) == dict(det_every=5)
    assert schedule_of(o(boxes=None, merge_iou=0.5, det_every=3)) == dict(det_every=3,
                                                                          merge_iou=0.5)
    with pytest.raises(CLIError, match=r'^merge_iou must be an IoU in \[0, 1\], got 1.5$'):
        check_model_options(_opts(boxes=__file__, merge_iou=1.5), param_name)


@pytest.mark.parametrize('backend,recogniser', [('onnxruntime', 'onnxruntime'),
                                                ('torch', 'torch')])
def test_the_recogniser_runs_on_the_pose_networks_runtime(tmp_path, backend, recogniser):
    """With an ONNX back-end the tools' recogniser runs on ONNX Runtime too (the stream's
    own build does the same); with torch, on torch."""
    from helpers import ZOO_M_B
    from lowlight_mm.apis.stream_setup import build_stream
    from toy_models import rtmdet_tiny_config, save_random_rtmdet_checkpoint
    det_ckpt = save_random_rtmdet_checkpoint(tmp_path / 'det.pth')
    opts = SimpleNamespace(
        boxes=None, video_id='', det_every=5, merge_iou=None, threads=1, thresholds=None,
        backend=backend, det_backend=None, det_score_thr=0.3, det_config=rtmdet_tiny_config(),
        det_checkpoint=det_ckpt, device='cpu', pose_config=ZOO_M_B[0],
        pose_checkpoint=ZOO_M_B[1], flip_test=False, action_config=ZOO_STGCN[0],
        action_checkpoint=ZOO_STGCN[1], labels=None, window=48, stride=8, smoothing=1.0)
    _, _, _, action = build_stream(opts, source='clip.mp4', fps=25.0)
    assert action.backend == recogniser
