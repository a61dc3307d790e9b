"""The ActionStream of an online tool's model options: both online tools build it here.

``tools/demo/video_actions.py`` (:mod:`.video_job`) and ``tools/ros2/social_node.py``
(:mod:`.social_node_job`) take the same model options under the same names:
``det_config``, ``det_checkpoint``, ``det_score_thr``, ``boxes``, ``pose_config``,
``pose_checkpoint``, ``action_config``, ``action_checkpoint``, ``thresholds``,
``labels``, ``det_every``, ``backend``, ``threads``, ``flip_test``, ``window``,
``stride``, ``smoothing``, ``device``, ``video_id`` (and, optional,
``merge_iou``, ``det_backend``, ``det_onnx``, ``pose_onnx``). ``opts`` below
is any object with those attributes: either tool's argparse namespace.

Both tools follow one rule for each of these (docs/social.md, "Same settings
as video_actions.py"):

* **merge IoU**: with a detector, a followed box gives way to a detection at
  ``merge_iou`` or more; unset (None), :class:`~.follow.Schedule`'s default.
* **video id**: the boxes of ``boxes`` served are those of ``video_id`` when
  given, else of the source's name (:func:`video_id_of`).

Every error is one :class:`~lowlight_mm.utils.cli.CLIError` line naming the
option as the user wrote it: ``flag`` turns a name into its spelling,
:func:`cli_flag` (``--det-config``, a command line) or :func:`param_name`
(``det_config``, a ROS 2 parameters file).
"""
import os.path as osp
from typing import Callable, List, Optional, Tuple

from ..datasets.arid import ARID5_NAMES, ARID5_NTU60
from ..datasets.toy_actions import ACTIONS
from ..utils.cli import CLIError

__all__ = ['cli_flag', 'param_name', 'check_model_options', 'resolve_backend', 'class_names',
           'keypoint_threshold', 'video_id_of', 'boxes_hook', 'schedule_of', 'build_stream']

MODEL_FILES = ('pose_checkpoint', 'det_checkpoint', 'action_checkpoint', 'boxes')


def cli_flag(name: str) -> str:
    """``det_config`` as a command line spells it: ``--det-config``."""
    return '--' + name.replace('_', '-')


def param_name(name: str) -> str:
    """``det_config`` as a parameters file spells it: unchanged."""
    return name


def check_model_options(opts, flag: Callable[[str], str] = cli_flag) -> None:
    """Refuse contradictory or missing model inputs, before any model is built."""
    if bool(opts.det_config) == bool(opts.boxes):
        raise CLIError(f'give {flag("det_config")}/{flag("det_checkpoint")} or {flag("boxes")}')
    if bool(opts.action_config) != bool(opts.action_checkpoint):
        raise CLIError(f'{flag("action_config")} and {flag("action_checkpoint")} go together')
    for name in MODEL_FILES:
        v = getattr(opts, name)
        if v and not osp.exists(v):
            raise CLIError(f'{flag(name)} {v}: no such file')
    iou = getattr(opts, 'merge_iou', None)
    if iou is not None and not 0 <= iou <= 1:
        raise CLIError(f'{flag("merge_iou")} must be an IoU in [0, 1], got {iou}')


def resolve_backend(name: str) -> str:
    """``'auto'``: ``'onnxruntime'`` where it is installed, else ``'torch'``; others as given."""
    if name != 'auto':
        return name
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return 'torch'
    return 'onnxruntime'


def class_names(spec: Optional[str], num_outputs: int,
                flag: Callable[[str], str] = cli_flag) -> Tuple[Optional[List[str]],
                                                                Optional[List[int]]]:
    """Class names and the class subset of a ``labels`` option, given the recogniser's outputs.

    ``spec``: None or ``''`` (the checkpoint's names), ``'toy'`` (the toy world's
    :data:`~lowlight_mm.datasets.toy_actions.ACTIONS`), ``'arid5'`` (a 5-way
    ARID-5 head named, or the ARID-5 classes picked from a 60-way NTU-60 one),
    or a file of names, one a line.
    """
    if not spec:
        return None, None
    if spec == 'toy':
        return list(ACTIONS), None
    if spec == 'arid5':
        if num_outputs == len(ARID5_NAMES):  # a head cut to ARID-5 (the ARID-5 config)
            return list(ARID5_NAMES), None
        if num_outputs == 60:
            return list(ARID5_NAMES), list(ARID5_NTU60)
        raise CLIError(f'{flag("labels")} arid5 needs a 60-way NTU-60 head (the ARID-5 classes '
                       f'are picked from it) or a 5-way ARID-5 head; this one gives '
                       f'{num_outputs}')
    try:
        with open(spec, encoding='utf-8') as f:
            return [ln.strip() for ln in f if ln.strip()], None
    except OSError as e:
        raise CLIError(f'{flag("labels")} {spec}: cannot read: {e}') from None


def keypoint_threshold(spec: Optional[str], flag: Callable[[str], str] = cli_flag):
    """A ``thresholds`` option: None (``''`` too), a fit_threshold.py JSON path, or a number."""
    if not spec:
        return None
    if osp.isfile(spec):
        return spec
    try:
        return float(spec)
    except ValueError:
        raise CLIError(f'{flag("thresholds")} {spec}: neither a number nor a file') from None


def video_id_of(opts, source: Optional[str],
                flag: Callable[[str], str] = cli_flag) -> Optional[str]:
    """The video whose boxes ``opts.boxes`` serves (None without boxes).

    ``opts.video_id`` when given, else the source's name: the stem of its file
    or folder (``video_actions.py``'s SOURCE, a camera index as written; the
    node's ``input_bag``, ``night_run/`` or ``night_run.mcap`` naming
    ``night_run``). The boxes file's own name plays no part: one file may hold
    the boxes of many videos (docs/extract_poses.md).

    Raises:
        CLIError: boxes, no ``video_id`` and no source name (a live topic).
    """
    if not opts.boxes:
        return None
    if opts.video_id:
        return opts.video_id
    if source is None or str(source) == '':
        raise CLIError(f'{flag("boxes")} on a live source needs {flag("video_id")}: the video '
                       'id is otherwise the source\'s file name, and a live topic has none')
    return osp.splitext(osp.basename(str(source).rstrip('/')))[0]


def schedule_of(opts) -> dict:
    """The ActionStream ``schedule`` of the options: with boxes, every frame a detection frame
    and nothing merged; with a detector, ``det_every`` and ``merge_iou`` when it is set (None
    or absent: :class:`~.follow.Schedule`'s default)."""
    if opts.boxes:
        return dict(det_every=1, merge_iou=None)
    schedule = dict(det_every=opts.det_every)
    if getattr(opts, 'merge_iou', None) is not None:
        schedule['merge_iou'] = opts.merge_iou
    return schedule


def boxes_hook(path: str, video_id: str, score_thr: float,
               flag: Callable[[str], str] = cli_flag) -> Callable:
    """The ActionStream ``boxes_hook`` that serves a ``--boxes`` table's boxes of one video."""
    from .boxes import read_boxes
    table = read_boxes(path, score_thr=score_thr)
    if table.key_of(video_id) is None:
        raise CLIError(f'{flag("boxes")} {path}: no boxes of video {video_id!r} '
                       f'({flag("video_id")})')

    def hook(index, _boxes):
        return table.boxes(video_id, index)
    return hook


def build_stream(opts, *, source: Optional[str] = None, fps: Optional[float] = None,
                 flag: Callable[[str], str] = cli_flag):
    """(ActionStream, detector or None, pose, action model or None) of the options.

    Args:
        opts: the model options (module doc); the schedule is :func:`schedule_of`'s.
        source (str, optional): the source's name, whose stem is the video id of
            ``opts.boxes`` unless ``opts.video_id`` is given (:func:`video_id_of`);
            None for a live topic.
        fps (float, optional): the stream's frame rate for sources without one.
        flag: how errors spell an option (module doc).
    """
    import torch

    from .action_model import ActionModel
    from .backends import ONNX_BACKENDS
    from .inference import BatchTopdownPose, PersonDetector
    from .stream import ActionStream
    torch.set_num_threads(opts.threads)
    thr = keypoint_threshold(opts.thresholds, flag)
    backend = resolve_backend(opts.backend)
    det_backend = getattr(opts, 'det_backend', None)
    det_backend = backend if det_backend is None else resolve_backend(det_backend)
    det = hook = None
    if opts.boxes:
        hook = boxes_hook(opts.boxes, video_id_of(opts, source, flag), opts.det_score_thr,
                          flag)
    else:
        det = PersonDetector(opts.det_config, opts.det_checkpoint, device=opts.device,
                             score_thr=opts.det_score_thr, backend=det_backend,
                             onnx_file=getattr(opts, 'det_onnx', None), threads=opts.threads)
    pose = BatchTopdownPose(opts.pose_config, opts.pose_checkpoint, device=opts.device,
                            backend=backend, flip_test=opts.flip_test,
                            onnx_file=getattr(opts, 'pose_onnx', None), threads=opts.threads)
    # the recogniser on ONNX Runtime when the pose network is (float: INT8 is not offered
    # for the ST-GCN), as ActionStream(build=...) builds it
    action = ActionModel((opts.action_config, opts.action_checkpoint), thr,
                         device=opts.device,
                         backend='onnxruntime' if backend in ONNX_BACKENDS else 'torch',
                         threads=opts.threads) if opts.action_config else None
    labels, subset = class_names(opts.labels, action.num_outputs if action else 0, flag)
    stream = ActionStream(det, pose, action, labels=labels, class_subset=subset,
                          schedule=schedule_of(opts), boxes_hook=hook, fps=fps,
                          recognition=dict(window=opts.window, stride=opts.stride,
                                           smoothing=opts.smoothing),
                          build=dict(device=opts.device))
    return stream, det, pose, action
