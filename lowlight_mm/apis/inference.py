"""Frames, person boxes and batched top-down poses: the core of offline and online inference.

Three pieces, shared by :mod:`lowlight_mm.apis.extract` (videos to pose files)
and the streaming recogniser:

* :func:`iter_frames`: BGR frames from a video file (OpenCV), a folder of
  images, a camera index or any iterable of arrays, with their index and time.
* :class:`PersonDetector`: any mmdet detector (config + checkpoint, built by
  ``mmdet.apis.init_detector``), run on several frames per forward pass, its
  output reduced to person boxes ``(n, 5)`` = ``x1, y1, x2, y2, score``.
* :class:`BatchTopdownPose`: any top-down MMPose model (``mmpose.apis.init_model``),
  with the persons of one or of several frames in one forward pass, instead of
  one ``inference_topdown`` call per frame (mmaction2's ``pose_inference``),
  each re-reading the frame from disk.

mmdet, mmpose and torch are imported when a model is built, not at import.
"""
import copy
import os
import os.path as osp
import queue
import re
import threading
import time
from dataclasses import dataclass
from typing import Iterable, Iterator, List, Optional, Sequence, Union

import numpy as np

from ..checkpoint import check_checkpoint_fits, read_checkpoint
from ..utils.cli import InputError
from ..utils.pipelines import model_test_pipeline, transform_type
from .backends import ONNX_BACKENDS, check_backend

__all__ = ['resolve_config', 'init_upstream', 'IMAGE_EXTS', 'VIDEO_EXTS', 'FrameSourceError',
           'Frame', 'iter_frames', 'prefetched', 'list_frame_files', 'chunked',
           'PersonDetector', 'BatchTopdownPose', 'PosePrediction']

IMAGE_EXTS = ('.jpg', '.jpeg', '.png', '.bmp', '.tif', '.tiff', '.webp')
VIDEO_EXTS = ('.avi', '.mp4', '.mkv', '.mov', '.webm', '.mpg', '.mpeg', '.m4v', '.wmv')


def resolve_config(config):
    """A config path, with ``'mmdet::x.py'``-style names resolved to the package's copy.

    mmengine resolves ``pkg::`` only inside ``_base_``; a model config given on
    the command line may use it too. Other values pass through unchanged.
    """
    if isinstance(config, str) and '::' in config:
        import importlib
        pkg, rel = config.split('::', 1)
        try:
            mod = importlib.import_module(pkg)
        except ImportError:
            raise InputError(f'{config}: package {pkg!r} is not installed') from None
        path = osp.join(osp.dirname(mod.__file__), '.mim', 'configs', rel)
        if not osp.isfile(path):
            raise InputError(f'{config}: {pkg} ships no config {rel!r} (looked for {path})')
        return path
    return config


def init_upstream(init, config, checkpoint, **kwargs):
    """Build a model with an upstream ``init``, leaving a Config given as it was.

    mmdet's ``init_detector``, mmpose's ``init_model`` and mmaction2's
    ``init_recognizer`` edit a Config object they are given (they merge
    ``cfg_options`` into it and clear the backbone's ``init_cfg``): a second
    model built from it would stack the options, and training from it would
    lose the backbone's pretrained init. Here a Config is copied first. The
    default scope they set is left set, as upstream intends: mmdet's
    ``inference_detector`` builds its pipeline in it.

    Args:
        init (callable): ``init(config, checkpoint, **kwargs)``.
        config (str | mmengine.Config): a path (``pkg::`` names resolved), or a Config.
        checkpoint (str, optional): passed on.
        **kwargs: passed on (``device``, ``cfg_options``).

    Raises:
        lowlight_mm.checkpoint.CheckpointMismatchError: the checkpoint does not
            fit the model exactly (strict loading,
            :func:`lowlight_mm.checkpoint.check_checkpoint_fits`).
    """
    from mmengine.config import Config
    if isinstance(config, Config):
        config = copy.deepcopy(config)
    # extraction and online use load strictly: a checkpoint of another
    # model is refused with its key counts, and a file that is none in one line
    ckpt = read_checkpoint(checkpoint) if checkpoint is not None else None
    model = init(resolve_config(config), checkpoint, **kwargs)
    if ckpt is not None:
        check_checkpoint_fits(model, ckpt, f'the model of {getattr(config, "filename", config)}',
                              name=checkpoint)
    return model


class FrameSourceError(InputError):
    """A video, folder or camera that gives no (or a bad) frame; the message names it."""


@dataclass
class Frame:
    """One decoded frame.

    Attributes:
        index (int): 0-based position in the source.
        time (float): Seconds from the start (the container's timestamp for
            videos, ``index / fps`` otherwise).
        image (np.ndarray): ``(H, W, 3)`` uint8 BGR.
    """
    index: int
    time: float
    image: np.ndarray


_NUM = re.compile(r'(\d+)')


def _natural_key(name: str):
    # 'img_2.jpg' before 'img_10.jpg': frame folders are rarely zero-padded to one width.
    return [int(t) if t.isdigit() else t for t in _NUM.split(name)]


def list_frame_files(folder: str) -> List[str]:
    """The image files directly in ``folder``, in natural (numeric-aware) order."""
    try:
        names = os.listdir(folder)
    except OSError as e:
        raise FrameSourceError(f'{folder}: cannot list frames: {e}') from None
    names = [n for n in names if n.lower().endswith(IMAGE_EXTS)
             and osp.isfile(osp.join(folder, n))]
    return [osp.join(folder, n) for n in sorted(names, key=_natural_key)]


def _iter_video(path: str, on_bad: str, fps: Optional[float]) -> Iterator[Frame]:
    import cv2
    if not osp.isfile(path):
        raise FrameSourceError(f'{path}: no such video file')
    cap = cv2.VideoCapture(path)
    try:
        if not cap.isOpened():
            raise FrameSourceError(f'{path}: cannot open the video (corrupt, empty or an '
                                   'unsupported codec)')
        rate = fps or cap.get(cv2.CAP_PROP_FPS) or 30.0
        i = 0
        while True:
            ok, img = cap.read()
            if not ok or img is None:
                break
            ms = cap.get(cv2.CAP_PROP_POS_MSEC)
            # Some containers report no timestamps: fall back to the nominal rate.
            t = ms / 1000.0 if ms and ms > 0 and fps is None else i / rate
            yield Frame(i, float(t), img)
            i += 1
        if i == 0:
            raise FrameSourceError(f'{path}: no frame could be decoded (corrupt or empty '
                                   'video)')
    finally:
        cap.release()


def _iter_folder(folder: str, on_bad: str, fps: float) -> Iterator[Frame]:
    import cv2
    files = list_frame_files(folder)
    if not files:
        raise FrameSourceError(f'{folder}: no image files ({", ".join(IMAGE_EXTS)})')
    good = 0
    for i, f in enumerate(files):
        img = cv2.imread(f, cv2.IMREAD_COLOR)
        if img is None:
            if on_bad == 'raise':
                raise FrameSourceError(f'{f}: cannot decode frame {i} of {folder}')
            continue
        good += 1
        yield Frame(i, i / fps, img)
    if not good:
        raise FrameSourceError(f'{folder}: none of its {len(files)} images could be decoded')


def _iter_camera(index: int, fps: Optional[float]) -> Iterator[Frame]:
    import cv2
    cap = cv2.VideoCapture(index)
    try:
        if not cap.isOpened():
            raise FrameSourceError(f'camera {index}: cannot open it')
        t0, i = time.monotonic(), 0
        while True:
            ok, img = cap.read()
            if not ok or img is None:
                return  # the camera went away: the stream ends, the caller decides
            yield Frame(i, time.monotonic() - t0, img)
            i += 1
    finally:
        cap.release()


def _iter_arrays(frames: Iterable, on_bad: str, fps: float) -> Iterator[Frame]:
    for i, img in enumerate(frames):
        if isinstance(img, Frame):
            yield img
            continue
        ok = (isinstance(img, np.ndarray) and img.ndim == 3 and img.shape[2] == 3
              and img.shape[0] > 0 and img.shape[1] > 0)
        if not ok:
            if on_bad == 'raise':
                raise FrameSourceError(f'frame {i}: expected an (H, W, 3) BGR array, got '
                                       f'{getattr(img, "shape", type(img).__name__)}')
            continue
        yield Frame(i, i / fps, np.ascontiguousarray(img, np.uint8))


def prefetched(items: Iterable, depth: int = 2) -> Iterator:
    """The items of ``items``, in order, produced up to ``depth`` ahead by a background thread.

    For decoders that release the GIL (OpenCV's ``VideoCapture.read`` and
    ``imread``): the next frame decodes on another core while the caller
    runs its networks and Python on this one. The items are the ones the
    iterator gives, in its order; an exception it raises is raised here, at
    the item where it occurred. Closing the returned generator (or dropping
    it) stops the thread, which closes ``items`` (a video is released).

    Args:
        items (iterable): Consumed in the background thread only.
        depth (int): Items decoded ahead at most (>= 1).
    """
    if depth < 1:
        raise ValueError(f'depth must be >= 1, got {depth}')
    q: 'queue.Queue' = queue.Queue(depth)
    stop = threading.Event()

    def put(item) -> bool:
        while not stop.is_set():
            try:
                q.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def work():
        it = iter(items)
        try:
            for x in it:
                if not put((0, x)):
                    return
            put((1, None))
        except BaseException as e:  # handed to the consumer, raised there
            put((2, e))
        finally:
            close = getattr(it, 'close', None)
            if close is not None:
                close()

    def consume():
        th = threading.Thread(target=work, name='lowlight_mm-prefetch', daemon=True)
        th.start()
        try:
            while True:
                kind, x = q.get()
                if kind == 0:
                    yield x
                elif kind == 1:
                    return
                else:
                    raise x
        finally:
            stop.set()
            th.join()

    return consume()


def iter_frames(source: Union[str, int, Iterable], on_bad: str = 'raise',
                fps: Optional[float] = None, prefetch: int = 0) -> Iterator[Frame]:
    """Frames of a video file, a folder of images, a camera or an iterable of arrays.

    Args:
        source: A video path (``.avi``, ``.mp4``, anything OpenCV decodes), a
            folder of images (natural order of the file names; the position is
            the frame index), a camera index (int), or an iterable of
            ``(H, W, 3)`` uint8 BGR arrays (or :class:`Frame`).
        on_bad (str): A frame of a folder or iterable that cannot be decoded:
            ``'raise'`` a :class:`FrameSourceError` naming it, or ``'skip'`` it
            (its index is then missing from the output).
        fps (float, optional): Frame rate for the times; default the video's
            own rate, 30 for folders and arrays.
        prefetch (int): For a video file or a folder: decode up to this many
            frames ahead in a background thread (:func:`prefetched`; the same
            frames, times and errors); 0: in the caller's thread. Cameras and
            iterables are read in the caller's thread.

    Yields:
        Frame: In source order.

    Raises:
        FrameSourceError: The source cannot be opened or yields no frame.
    """
    if on_bad not in ('raise', 'skip'):
        raise ValueError(f"on_bad must be 'raise' or 'skip', got {on_bad!r}")
    if isinstance(source, (int, np.integer)) and not isinstance(source, bool):
        return _iter_camera(int(source), fps)
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        it = _iter_folder(path, on_bad, fps or 30.0) if osp.isdir(path) else \
            _iter_video(path, on_bad, fps)
        return prefetched(it, int(prefetch)) if prefetch else it
    return _iter_arrays(source, on_bad, fps or 30.0)


def chunked(items: Iterable, size: int) -> Iterator[list]:
    """Consecutive lists of ``size`` items (the last may be shorter)."""
    if size < 1:
        raise ValueError(f'size must be >= 1, got {size}')
    buf = []
    for x in items:
        buf.append(x)
        if len(buf) == size:
            yield buf
            buf = []
    if buf:
        yield buf


# ---------------------------------------------------------------------------
# detection
# ---------------------------------------------------------------------------
def _choose_lean(lean: Optional[bool], backend: str, why_not: Optional[str], what: str) -> bool:
    check_backend(backend)
    if lean is None:
        lean = why_not is None or backend in ONNX_BACKENDS
    if lean and why_not is not None:
        raise InputError(why_not if why_not.startswith('the lean') else
                         f'the lean {what} path cannot run this model: {why_not}')
    if backend in ONNX_BACKENDS and not lean:
        raise ValueError(f'backend {backend!r} runs the lean path; lean=False takes torch')
    return bool(lean)


def _xyxy_valid(boxes: np.ndarray, min_size: float) -> np.ndarray:
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    return np.isfinite(boxes[:, :4]).all(1) & (w >= min_size) & (h >= min_size)


class PersonDetector:
    """Person boxes from any mmdet detector, several frames per forward pass.

    The detector's own test pipeline prepares each frame (with mmdet's
    ``LoadImageFromNDArray`` in place of the file loader, as
    ``mmdet.apis.inference_detector`` does), the frames of a batch go through
    one ``model.test_step``, and its detections are kept when their label is
    ``category`` and their score at least ``score_thr``.

    Args:
        config: An mmdet config path or :class:`mmengine.Config`, or a built
            detector (``nn.Module`` with ``cfg``, as ``init_detector`` returns).
        checkpoint (str, optional): Its weights.
        device (str): Torch device.
        score_thr (float): Least box score kept.
        category (int): The person class index of the detector (0 for COCO).
        batch_size (int): Frames per forward pass.
        min_size (float): Boxes narrower or lower than this (pixels) are dropped;
            a degenerate box gives a pose model nothing to look at.
        cfg_options (dict, optional): Overrides merged into the config.
        backend (str): ``'torch'``, ``'onnxruntime'`` or ``'onnxruntime-int8'``
            (the ONNX ones need the lean path).
        lean (bool, optional): Pre-processing and, for RTMDet's heads, box
            decoding and NMS in numpy (:class:`~.lean.LeanDetector`; other
            heads decode by their own ``predict_by_feat``) instead of mmdet's
            per-sample pipeline; default: lean when the config allows it.
            :attr:`path` says which runs.
        onnx_file (str, optional): The exported network for the ONNX back-ends
            (``tools/deployment/export_onnx.py``, with ``--int8`` for
            ``'onnxruntime-int8'``); default: exported (and quantised) now.
        threads (int, optional): ONNX Runtime intra-op threads.
    """

    def __init__(self, config, checkpoint: Optional[str] = None, device: str = 'cpu',
                 score_thr: float = 0.5, category: int = 0, batch_size: int = 1,
                 min_size: float = 1.0, cfg_options: Optional[dict] = None,
                 backend: str = 'torch', lean: Optional[bool] = None,
                 onnx_file: Optional[str] = None, threads: Optional[int] = None):
        import torch.nn as nn
        from mmengine.dataset import Compose
        from mmengine.registry import DefaultScope
        from mmdet.utils import get_test_pipeline_cfg
        if isinstance(config, nn.Module):
            self.model = config
        else:
            from mmdet.apis import init_detector
            self.model = init_upstream(init_detector, config, checkpoint,
                                       device=device, cfg_options=cfg_options)
        self.model.eval()
        # A deep copy: Config.copy() is shallow, and editing the loader in place
        # would break later file-path calls of inference_detector on this model.
        pipeline = copy.deepcopy(get_test_pipeline_cfg(self.model.cfg))
        pipeline[0].type = 'mmdet.LoadImageFromNDArray'
        # Ground-truth loading has no data at inference (inference_detector keeps
        # it, and mmdet's LoadAnnotations skips missing keys; drop it all the same).
        pipeline = [t for t in pipeline if transform_type(t) != 'LoadAnnotations']
        # Unprefixed transform names are mmdet's whatever scope is current now.
        with DefaultScope.overwrite_default_scope(self.model.cfg.get('default_scope', 'mmdet')):
            self.pipeline = Compose(pipeline)
        self.score_thr = float(score_thr)
        self.category = int(category)
        self.batch_size = int(batch_size)
        self.min_size = float(min_size)
        if self.batch_size < 1:
            raise ValueError(f'batch_size must be >= 1, got {batch_size}')
        from .lean import LeanDetector, lean_detector_support
        self.lean = _choose_lean(lean, backend, lean_detector_support(self.model), 'detector')
        self.backend = backend
        self._lean = LeanDetector(self.model, backend, onnx_file, threads, device) \
            if self.lean else None

    @property
    def path(self) -> str:
        """Which path runs, for the knob line of a tool: e.g. ``'lean numpy, onnxruntime'``."""
        if not self.lean:
            return 'mmdet pipeline, torch'
        return f'lean numpy, {self.backend}' + \
            ('' if self._lean.decoding == 'numpy' else ', torch decoding')

    def raw(self, images: Sequence[np.ndarray]) -> list:
        """mmdet's ``DetDataSample`` of each image, unfiltered, ``batch_size`` at a time."""
        import torch
        out = []
        for batch in chunked(images, self.batch_size):
            data = [self.pipeline(dict(img=img, img_id=0)) for img in batch]
            inputs = dict(inputs=[d['inputs'] for d in data],
                          data_samples=[d['data_samples'] for d in data])
            with torch.no_grad():
                out.extend(self.model.test_step(inputs))
        return out

    def __call__(self, images: Sequence[np.ndarray]) -> List[np.ndarray]:
        """Person boxes of each image.

        Args:
            images (list[np.ndarray]): ``(H, W, 3)`` uint8 BGR frames.

        Returns:
            list[np.ndarray]: per image, ``(n, 5)`` float32 ``x1, y1, x2, y2,
            score``, highest score first.
        """
        if self.lean:
            dets = [d for batch in chunked(images, self.batch_size) for d in self._lean(batch)]
        else:
            dets = []
            for sample in self.raw(images):
                inst = sample.pred_instances.cpu().numpy()
                dets.append((inst.bboxes, inst.scores, inst.labels))
        res = []
        for bboxes, scores, labels in dets:
            keep = (labels == self.category) & (scores >= self.score_thr)
            boxes = np.concatenate([bboxes[keep], scores[keep, None]], 1)
            boxes = boxes[_xyxy_valid(boxes, self.min_size)].astype(np.float32)
            res.append(boxes[np.argsort(-boxes[:, 4], kind='stable')])
        return res


# ---------------------------------------------------------------------------
# pose
# ---------------------------------------------------------------------------
@dataclass
class PosePrediction:
    """The persons of one frame.

    Attributes:
        keypoints (np.ndarray): ``(n, K, 2)`` float32 pixel coordinates.
        keypoint_scores (np.ndarray): ``(n, K)`` float32.
        bboxes (np.ndarray): ``(n, 4)`` float32 xyxy, the boxes the poses came from.
        bbox_scores (np.ndarray): ``(n,)`` float32 detector scores.
    """
    keypoints: np.ndarray
    keypoint_scores: np.ndarray
    bboxes: np.ndarray
    bbox_scores: np.ndarray

    def __len__(self) -> int:
        return int(self.keypoints.shape[0])

    def to_dict(self) -> dict:
        """The ``pred_instances`` dict of ``mmaction.apis.pose_inference``."""
        return dict(keypoints=self.keypoints, keypoint_scores=self.keypoint_scores,
                    bboxes=self.bboxes, bbox_scores=self.bbox_scores)


class BatchTopdownPose:
    """A top-down MMPose model over all persons of several frames at once.

    Every (frame, box) pair goes through the model's own test pipeline (with
    the image given as an array, as ``inference_topdown`` does), and up to
    ``batch_size`` of them, from as many frames as it takes, go through one
    ``model.test_step``. The numbers equal ``inference_topdown`` per frame on
    the same boxes (the model is in eval mode; batch norm uses its running
    statistics), at one forward pass per ``batch_size`` persons.

    Args:
        config: An mmpose config path or :class:`mmengine.Config`, or a built
            model (``nn.Module`` with ``cfg`` and ``dataset_meta``, as
            ``mmpose.apis.init_model`` returns).
        checkpoint (str, optional): Its weights.
        device (str): Torch device.
        batch_size (int): Persons per forward pass.
        cfg_options (dict, optional): Overrides merged into the config.
        backend (str): ``'torch'``, ``'onnxruntime'`` or ``'onnxruntime-int8'``
            (the ONNX ones need the lean path).
        lean (bool, optional): Crops, normalisation and decoding in numpy for
            all persons at once (:class:`~.lean.LeanTopdownPose`) instead of
            mmpose's per-sample pipeline; default: lean when the model allows
            it (SIKR heads). :attr:`path` says which runs.
        flip_test (bool, optional): Override the config's ``test_cfg.flip_test``
            (online tools turn it off: half the pose cost).
        onnx_file (str, optional): The exported network for the ONNX back-ends;
            default: exported (and quantised) now.
        threads (int, optional): ONNX Runtime intra-op threads.
    """

    def __init__(self, config, checkpoint: Optional[str] = None, device: str = 'cpu',
                 batch_size: int = 64, cfg_options: Optional[dict] = None,
                 backend: str = 'torch', lean: Optional[bool] = None,
                 flip_test: Optional[bool] = None, onnx_file: Optional[str] = None,
                 threads: Optional[int] = None):
        import torch.nn as nn
        from mmengine.dataset import Compose
        from mmengine.registry import DefaultScope
        if isinstance(config, nn.Module):
            self.model = config
        else:
            from mmpose.apis import init_model
            self.model = init_upstream(init_model, config, checkpoint,
                                       device=device, cfg_options=cfg_options)
        self.model.eval()
        if flip_test is not None:
            self.model.test_cfg = dict(self.model.test_cfg or {}, flip_test=bool(flip_test))
        self.flip_test = bool((self.model.test_cfg or {}).get('flip_test', False))
        with DefaultScope.overwrite_default_scope(self.model.cfg.get('default_scope', 'mmpose')):
            self.pipeline = Compose(model_test_pipeline(self.model.cfg))
        self.meta = dict(self.model.dataset_meta or {})
        self.num_keypoints = int(self.meta.get('num_keypoints', 17))
        self.batch_size = int(batch_size)
        if self.batch_size < 1:
            raise ValueError(f'batch_size must be >= 1, got {batch_size}')
        from .lean import LeanTopdownPose, lean_pose_support
        self.lean = _choose_lean(lean, backend, lean_pose_support(self.model), 'pose')
        self.backend = backend
        self._lean = LeanTopdownPose(self.model, backend, onnx_file, threads, self.flip_test,
                                     device) if self.lean else None

    @property
    def path(self) -> str:
        """Which path runs, e.g. ``'lean numpy, onnxruntime, flip off'``."""
        flip = 'flip on' if self.flip_test else 'flip off'
        return (f'lean numpy, {self.backend}, {flip}' if self.lean
                else f'mmpose pipeline, torch, {flip}')

    def _forward(self, items: list) -> list:
        import torch
        from mmengine.dataset import pseudo_collate
        with torch.no_grad():
            return self.model.test_step(pseudo_collate(items))

    def __call__(self, images: Sequence[np.ndarray],
                 boxes: Sequence[np.ndarray]) -> List[PosePrediction]:
        """Poses of the given persons.

        Args:
            images (list[np.ndarray]): F frames, ``(H, W, 3)`` uint8 BGR.
            boxes (list[np.ndarray]): per frame, ``(n_f, 4)`` xyxy or ``(n_f, 5)``
                xyxy + score boxes (a missing score counts as 1).

        Returns:
            list[PosePrediction]: one per frame, persons in box order.
        """
        if len(images) != len(boxes):
            raise ValueError(f'{len(images)} images but {len(boxes)} box arrays')
        if self.lean:
            return self._lean_call(images, boxes)
        k = self.num_keypoints
        owners, outs, pending = [], [], []
        kp_parts = [[] for _ in images]
        sc_parts = [[] for _ in images]

        def flush():
            if pending:
                outs.extend(self._forward(pending))
                pending.clear()

        norm_boxes = []
        for f, (img, b) in enumerate(zip(images, boxes)):
            b = _norm_boxes(b)
            norm_boxes.append(b)
            for row in b:
                info = dict(img=img, bbox=row[None, :4].copy(),
                            bbox_score=row[4:5].copy())
                info.update(self.meta)
                pending.append(self.pipeline(info))
                owners.append(f)
                if len(pending) == self.batch_size:
                    flush()
        flush()
        for f, sample in zip(owners, outs):
            inst = sample.pred_instances
            kp_parts[f].append(np.asarray(inst.keypoints, np.float32).reshape(-1, k, 2))
            sc_parts[f].append(np.asarray(inst.keypoint_scores, np.float32).reshape(-1, k))
        res = []
        for f, b in enumerate(norm_boxes):
            if kp_parts[f]:
                kp, sc = np.concatenate(kp_parts[f]), np.concatenate(sc_parts[f])
            else:
                kp, sc = np.zeros((0, k, 2), np.float32), np.zeros((0, k), np.float32)
            res.append(PosePrediction(kp, sc, np.ascontiguousarray(b[:, :4]),
                                      np.ascontiguousarray(b[:, 4])))
        return res

    def _lean_call(self, images, boxes) -> List[PosePrediction]:
        norm = [_norm_boxes(b) for b in boxes]
        kps, scs = [], []
        flat = [(f, row) for f, b in enumerate(norm) for row in b]
        for part in chunked(range(len(flat)), self.batch_size):
            frames = sorted({flat[i][0] for i in part})
            kp, sc = self._lean([images[f] for f in frames],
                                [np.stack([flat[i][1] for i in part if flat[i][0] == f])
                                 for f in frames])
            kps.append(kp)
            scs.append(sc)
        k = self.num_keypoints
        kp = np.concatenate(kps) if kps else np.zeros((0, k, 2), np.float32)
        sc = np.concatenate(scs) if scs else np.zeros((0, k), np.float32)
        res, i = [], 0
        for b in norm:
            n = len(b)
            res.append(PosePrediction(kp[i:i + n], sc[i:i + n], np.ascontiguousarray(b[:, :4]),
                                      np.ascontiguousarray(b[:, 4])))
            i += n
        return res


def _norm_boxes(b) -> np.ndarray:
    """``(n, 5)`` float32 xyxy + score from ``(n, 4)`` or ``(n, 5)`` (a missing score is 1)."""
    b = np.asarray(b, np.float32).reshape(-1, np.shape(b)[-1] if np.size(b) else 5)
    if b.shape[1] == 4:
        b = np.concatenate([b, np.ones((len(b), 1), np.float32)], 1)
    return b
