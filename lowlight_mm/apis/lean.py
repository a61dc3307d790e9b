"""The lean per-frame path: detector and pose pre- and post-processing in numpy, batched.

mmengine's per-sample pipeline (``Compose`` of dict transforms, data samples,
``pseudo_collate``, the data preprocessor) costs more per frame than a small
network does on a CPU (docs/benchmarks.md). Online, these classes do the same
arithmetic directly:

* :class:`LeanDetector`: the test pipeline's ``Resize`` (``mmcv.imrescale`` /
  ``imresize``) and ``Pad`` (``mmcv.impad``), the data preprocessor's channel
  order and normalisation in numpy, the network on a back-end
  (:mod:`.backends`), then scores, box decoding, NMS and rescaling: in numpy
  for RTMDet's heads (:class:`PointBoxDecoder`, equal to mmdet's), else by
  the head's own ``predict_by_feat``.
* :class:`LeanTopdownPose`: mmpose's ``GetBBoxCenterScale`` + ``TopdownAffine``
  as one ``cv2.warpAffine`` a person, all persons normalised and run at once,
  and the SIKR decoding (sigmoid, max confidence, normalised soft-argmax) in
  numpy, with mmpose's flip test when asked.

Both take the pipeline parameters from the model's own config and refuse a
config whose test pipeline has a transform they do not reproduce, naming it
(use the mmdet / mmpose pipeline then: ``lean=False``). The module imports
torch; :mod:`.inference` imports it only when a model is built.
"""
from typing import List, Optional, Sequence, Tuple

import numpy as np
from torch import nn

from ..utils.cli import InputError
from ..utils.pipelines import find_transform, model_test_pipeline, transform_type
from .backends import (ONNX_BACKENDS, OnnxNet, TorchNet, check_backend, export_onnx,
                       is_int8_graph, quantize_onnx)
from .calibration import toy_calibration_images
from .int8_graph import export_int8_ready

__all__ = ['LeanDetector', 'LeanTopdownPose', 'PoseNetwork', 'DetectorNetwork',
           'PointBoxDecoder', 'nms', 'batched_nms', 'sikr_decode', 'lean_pose_support',
           'lean_detector_support', 'numpy_decode_support', 'find_step', 'backend_net', 'CALIB_IMAGES']

# toy-world images an INT8 graph is calibrated on when it is quantised at start-up
CALIB_IMAGES = 32


def find_step(pipeline, name: str) -> Optional[dict]:
    """The first transform of type ``name`` in ``pipeline``, or None (:func:`find_transform`)."""
    i = find_transform(pipeline, name)
    return None if i is None else pipeline[i]


def _normalise_into(out: np.ndarray, images: np.ndarray, mean: np.ndarray, std: np.ndarray,
                    bgr_to_rgb: bool) -> np.ndarray:
    """``(x - mean) / std`` of ``(..., H, W, 3)`` uint8 images into ``(..., 3, H, W)`` float32
    ``out``, channels reversed first when ``bgr_to_rgb``: the data preprocessors' arithmetic,
    one channel plane at a time (no transposed float copy of the whole batch).

    Args:
        out (np.ndarray): ``(..., 3, H, W)`` float32, written in place.
        images (np.ndarray): ``(..., H, W, 3)`` uint8.
        mean, std (np.ndarray): 3 values each (any shape).

    Returns:
        np.ndarray: ``out``.
    """
    mean, std = np.ravel(mean).astype(np.float32), np.ravel(std).astype(np.float32)
    for c in range(3):
        plane = out[..., c, :, :]
        np.subtract(images[..., 2 - c if bgr_to_rgb else c], mean[c], out=plane,
                    dtype=np.float32)
        np.divide(plane, std[c], out=plane)
    return out


# ---------------------------------------------------------------------------
# networks: what is exported and what a back-end runs
# ---------------------------------------------------------------------------
class PoseNetwork(nn.Module):
    """Backbone, neck and head forward of a top-down estimator: crops in, logits out."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, x):
        return self.model.head.forward(self.model.extract_feat(x))


class DetectorNetwork(nn.Module):
    """Backbone, neck and dense head forward of a detector: the head's output lists, flat."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, x):
        out = self.model.bbox_head.forward(self.model.extract_feat(x))
        return tuple(t for group in out for t in group)


def backend_net(module, backend, onnx_file, threads, example, names, dynamic_hw, device,
                 calibration=None):
    """The network on its back-end; ``calibration()`` gives the INT8 calibration batches."""
    check_backend(backend)
    if backend == 'torch':
        return TorchNet(module, device)
    if device != 'cpu':
        raise ValueError(f'backend {backend!r} runs on the CPU here, got device {device!r}')
    int8 = backend == 'onnxruntime-int8'
    if onnx_file is None:
        import os
        import tempfile
        # The session holds the graph in memory once built, so the exported file is
        # removed at once: no directory is left behind by a killed run or a worker.
        with tempfile.TemporaryDirectory(prefix='lowlight_mm_onnx_') as d:
            if int8 and isinstance(module, PoseNetwork):
                # the graph rewritten for ONNX Runtime's INT8 convolution kernel, as
                # export_onnx.py --int8 writes it (equal in float, checked at export)
                path = export_int8_ready(module, example, os.path.join(d, 'net.onnx'), names)
            else:
                path = export_onnx(module, example, os.path.join(d, 'net.onnx'), names,
                                   dynamic_hw=dynamic_hw)
            if int8:
                path = quantize_onnx(path, os.path.join(d, 'net_int8.onnx'), calibration())
            return OnnxNet(path, threads)
    net = OnnxNet(onnx_file, threads)
    if int8 != is_int8_graph(onnx_file):
        raise InputError(f'{onnx_file}: backend {backend!r} wants ' +
                         ('an INT8 graph (tools/deployment/export_onnx.py --int8)' if int8
                          else 'a float graph; this one is INT8 (use onnxruntime-int8)'))
    return net


# ---------------------------------------------------------------------------
# pose
# ---------------------------------------------------------------------------
def lean_pose_support(model) -> Optional[str]:
    """None when :class:`LeanTopdownPose` reproduces ``model``'s test path, else why not."""
    pipeline = model_test_pipeline(model.cfg)
    types = [transform_type(t) for t in pipeline]
    for t in types:
        if t not in ('LoadImage', 'GetBBoxCenterScale', 'TopdownAffine', 'PackPoseInputs'):
            return f'its test pipeline has {t}, which the lean path does not reproduce'
    affine = find_step(pipeline, 'TopdownAffine')
    if affine is None:
        return 'its test pipeline has no TopdownAffine'
    if affine.get('use_udp', False):
        return 'TopdownAffine(use_udp=True) is not reproduced'
    head = type(model.head).__name__
    if head != 'SIKRHead':
        return f'its head is {head}; the lean path decodes SIKRHead'
    if type(model.head.decoder).__name__ != 'RegressionLabel':
        return 'its SIKRHead decoder is not RegressionLabel'
    pre = model.data_preprocessor
    if getattr(pre, 'pad_size_divisor', 1) != 1:
        return 'its data preprocessor pads'
    return None


def sikr_decode(logits: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """SIKR's coordinates and confidences, as :func:`lowlight_mm.models.ops.sikr_coords`.

    Args:
        logits (np.ndarray): ``(B, K, H, W)`` raw head output.

    Returns:
        tuple: normalised ``(J_x / W, J_y / H)`` ``(B, K, 2)`` and the
        max-pixel sigmoid confidence ``(B, K)``, both float32.
    """
    conf = 1.0 / (1.0 + np.exp(-logits.astype(np.float32)))
    b, k, h, w = conf.shape
    scores = conf.reshape(b, k, h * w).max(-1)
    c_x = conf.sum(2)  # (B, K, W)
    c_y = conf.sum(3)  # (B, K, H)
    total = c_x.sum(-1)
    j_x = (c_x * np.arange(w, dtype=np.float32)).sum(-1) / total
    j_y = (c_y * np.arange(h, dtype=np.float32)).sum(-1) / total
    return np.stack([j_x / w, j_y / h], -1).astype(np.float32), scores.astype(np.float32)


def _warp_matrices(centers: np.ndarray, scales: np.ndarray, output_size) -> np.ndarray:
    """mmpose's ``get_warp_matrix(center, scale, rot=0, output_size)`` of many boxes at once.

    The same three float32 point pairs as mmpose builds (the centre, the
    centre moved half the scale width left, and the point a right angle from
    both), solved together in float64 as ``cv2.getAffineTransform`` solves each.

    Args:
        centers (np.ndarray): ``(n, 2)`` box centres.
        scales (np.ndarray): ``(n, 2)`` box scales (the aspect already fixed).
        output_size (tuple): ``(w, h)``.

    Returns:
        np.ndarray: ``(n, 2, 3)`` float64 affine matrices.
    """
    c = np.asarray(centers, np.float64)
    n = len(c)
    dw, dh = float(output_size[0]), float(output_size[1])
    src = np.zeros((n, 3, 2), np.float32)
    src[:, 0] = c
    src[:, 1, 0] = c[:, 0] + np.asarray(scales, np.float64)[:, 0] * -0.5
    src[:, 1, 1] = c[:, 1]
    dst = np.zeros((3, 2), np.float32)
    dst[0] = [dw * 0.5, dh * 0.5]
    dst[1] = dst[0] + np.array([dw * -0.5, 0.])
    # mmpose's _get_3rd_point, in float32: b + (-d_y, d_x) with d = a - b
    d = src[:, 0] - src[:, 1]
    src[:, 2] = src[:, 1] + np.stack([-d[:, 1], d[:, 0]], -1)
    dd = dst[0] - dst[1]
    dst[2] = dst[1] + np.array([-dd[1], dd[0]], np.float32)
    a = np.concatenate([src.astype(np.float64), np.ones((n, 3, 1))], -1)  # (n, 3, 3)
    b = np.broadcast_to(dst.astype(np.float64), (n, 3, 2))
    return np.linalg.solve(a, b).transpose(0, 2, 1)


class LeanTopdownPose:
    """A top-down SIKR pose model over many person boxes, pre/post-processing in numpy.

    Args:
        model: A built mmpose ``TopdownPoseEstimator`` (``init_model``).
        backend (str): ``'torch'`` or ``'onnxruntime'``.
        onnx_file (str, optional): The exported pose network for
            ``'onnxruntime'``; default: export it now to a temporary file.
        threads (int, optional): ONNX Runtime intra-op threads.
        flip_test (bool, optional): Average with the mirrored crop, as
            mmpose's test does; default the config's ``test_cfg.flip_test``.
        device (str): Torch device of the torch back-end.
    """

    def __init__(self, model, backend: str = 'torch', onnx_file: Optional[str] = None,
                 threads: Optional[int] = None, flip_test: Optional[bool] = None,
                 device: str = 'cpu'):
        why = lean_pose_support(model)
        if why is not None:
            raise InputError(f'the lean pose path cannot run this model: {why} '
                             '(use the mmpose pipeline: lean=False)')
        pipeline = model_test_pipeline(model.cfg)
        cs = find_step(pipeline, 'GetBBoxCenterScale') or {}
        affine = find_step(pipeline, 'TopdownAffine')
        self.padding = float(cs.get('padding', 1.25))
        self.input_size = tuple(int(v) for v in affine['input_size'])  # (w, h)
        pre = model.data_preprocessor
        self.mean = pre.mean.detach().cpu().numpy().reshape(1, 3, 1, 1).astype(np.float32)
        self.std = pre.std.detach().cpu().numpy().reshape(1, 3, 1, 1).astype(np.float32)
        self.bgr_to_rgb = bool(getattr(pre, '_channel_conversion', False))
        test_cfg = dict(model.test_cfg or {})
        self.flip_test = bool(test_cfg.get('flip_test', False)) if flip_test is None \
            else bool(flip_test)
        self.shift_coords = bool(test_cfg.get('shift_coords', True))
        meta = dict(model.dataset_meta or {})
        self.num_keypoints = int(meta.get('num_keypoints', model.head.num_joints))
        self.flip_indices = list(meta.get('flip_indices', range(self.num_keypoints)))
        self.backend = backend
        w, h = self.input_size
        self.net = backend_net(PoseNetwork(model), backend, onnx_file, threads,
                                np.zeros((1, 3, h, w), np.float32), ['logits'], False, device,
                                calibration=self.calibration_inputs)

    def calibration_inputs(self, num_images: Optional[int] = None) -> List[np.ndarray]:
        """INT8 calibration batches: the network inputs of toy-world people, day and night
        (``num_images`` toy images, default :data:`CALIB_IMAGES`).

        Returns:
            list[np.ndarray]: ``(n, 3, h, w)`` float32, the normalised crops of
            each image's people (:func:`~.calibration.toy_calibration_images`).
        """
        out = []
        for img, boxes in toy_calibration_images(num_images or CALIB_IMAGES):
            if len(boxes):
                out.append(self._normalise(self.crops([img], [boxes])[0]))
        return out

    def crops(self, images: Sequence[np.ndarray], boxes: Sequence[np.ndarray]):
        """Warped crops of all persons, with their centres and scales.

        Args:
            images (list[np.ndarray]): F frames ``(H, W, 3)`` uint8 BGR.
            boxes (list[np.ndarray]): per frame ``(n_f, >=4)`` xyxy boxes.

        Returns:
            tuple: ``(N, h, w, 3)`` uint8 crops, ``(N, 2)`` centres and ``(N, 2)``
            scales (mmpose's ``input_center`` / ``input_scale``), N = sum n_f.
        """
        import cv2
        from mmpose.structures.bbox import bbox_xyxy2cs
        w, h = self.input_size
        out = np.zeros((sum(len(b) for b in boxes), h, w, 3), np.uint8)
        centers = np.zeros((len(out), 2), np.float32)
        scales = np.zeros((len(out), 2), np.float32)
        i = 0
        for img, b in zip(images, boxes):
            if not len(b):
                continue
            c, s = bbox_xyxy2cs(np.asarray(b, np.float32)[:, :4], padding=self.padding)
            # TopdownAffine._fix_aspect_ratio
            sw, sh = s[:, :1], s[:, 1:]
            s = np.where(sw > sh * (w / h), np.hstack([sw, sw / (w / h)]),
                         np.hstack([sh * (w / h), sh]))
            for cj, mat in zip(c, _warp_matrices(c, s, (w, h))):
                cv2.warpAffine(img, mat, (w, h), dst=out[i], flags=cv2.INTER_LINEAR)
                i += 1
            centers[i - len(c):i], scales[i - len(c):i] = c, s
        return out, centers, scales

    def _normalise(self, crops: np.ndarray) -> np.ndarray:
        n, h, w, _ = crops.shape
        return _normalise_into(np.empty((n, 3, h, w), np.float32), crops, self.mean,
                               self.std, self.bgr_to_rgb)

    def __call__(self, images: Sequence[np.ndarray], boxes: Sequence[np.ndarray]):
        """Keypoints and scores of every box, in image pixels.

        Args:
            images (list[np.ndarray]): F frames ``(H, W, 3)`` uint8 BGR.
            boxes (list[np.ndarray]): per frame ``(n_f, >=4)`` xyxy boxes.

        Returns:
            tuple: ``(N, K, 2)`` float32 keypoints and ``(N, K)`` float32 scores,
            persons in frame then box order.
        """
        k = self.num_keypoints
        crops, centers, scales = self.crops(images, boxes)
        if not len(crops):
            return np.zeros((0, k, 2), np.float32), np.zeros((0, k), np.float32)
        x = self._normalise(crops)
        coords, scores = sikr_decode(self.net(x)[0])
        if self.flip_test:
            coords_f, scores_f = sikr_decode(self.net(x[..., ::-1].copy())[0])
            # mmpose.models.utils.tta.flip_coordinates on normalised coordinates
            coords_f = coords_f[:, self.flip_indices]
            coords_f[..., 0] = 1.0 - coords_f[..., 0]
            if self.shift_coords:
                coords_f[..., 0] -= 1.0 / self.input_size[0]
            coords = (coords + coords_f) * 0.5
            scores = (scores + scores_f[:, self.flip_indices]) * 0.5
        size = np.asarray(self.input_size, np.float32)
        kp = coords * size  # RegressionLabel.decode: input space
        # TopdownPoseEstimator.add_pred_to_datasample: back to the image
        kp = kp / size * scales[:, None] + centers[:, None] - 0.5 * scales[:, None]
        return kp.astype(np.float32), scores.astype(np.float32)


# ---------------------------------------------------------------------------
# detection
# ---------------------------------------------------------------------------
def _det_steps(model):
    """The ``(Resize, Pad)`` transforms of a detector's test pipeline (None where absent).

    Besides loading and packing, the lean path reproduces one ``Resize`` followed
    by one ``Pad``; any other transform, a second one or another order is refused.
    """
    from mmdet.utils import get_test_pipeline_cfg
    pipeline = list(get_test_pipeline_cfg(model.cfg))
    kinds = [transform_type(t) for t in pipeline]
    for kind in kinds:
        if not (kind.startswith('LoadImage') or
                kind in ('LoadAnnotations', 'PackDetInputs', 'Resize', 'Pad')):
            raise InputError(f'the lean detector path cannot run this model: its test '
                             f'pipeline has {kind} (use the mmdet pipeline: lean=False)')
    resize, pad = find_transform(pipeline, 'Resize'), find_transform(pipeline, 'Pad')
    if kinds.count('Resize') > 1 or kinds.count('Pad') > 1 or \
            (resize is not None and pad is not None and pad < resize):
        raise InputError('the lean detector path cannot run this model: it reproduces one '
                         f'Resize then one Pad, its test pipeline has {kinds} (use the mmdet '
                         'pipeline: lean=False)')
    return tuple(None if i is None else dict(pipeline[i]) for i in (resize, pad))


def lean_detector_support(model) -> Optional[str]:
    """None when :class:`LeanDetector` reproduces ``model``'s test path, else why not."""
    try:
        _det_steps(model)
    except InputError as e:
        return str(e)
    head = getattr(model, 'bbox_head', None)
    if head is None or not hasattr(head, 'predict_by_feat'):
        return 'it is not a one-stage dense detector (no bbox_head.predict_by_feat)'
    if getattr(model.data_preprocessor, 'batch_augments', None):
        return 'its data preprocessor has batch augments'
    return None


class LeanDetector:
    """A one-stage mmdet detector with numpy pre-processing on a torch or ONNX network.

    Args:
        model: A built mmdet detector (``init_detector``) with a dense
            ``bbox_head`` (RTMDet, YOLOX, ATSS, ...).
        backend (str): ``'torch'`` or ``'onnxruntime'``.
        onnx_file (str, optional): The exported network; default: export now.
        threads (int, optional): ONNX Runtime intra-op threads.
        device (str): Torch device of the torch back-end.
    """

    def __init__(self, model, backend: str = 'torch', onnx_file: Optional[str] = None,
                 threads: Optional[int] = None, device: str = 'cpu'):
        why = lean_detector_support(model)
        if why is not None:
            raise InputError(why if why.startswith('the lean') else
                             f'the lean detector path cannot run this model: {why} '
                             '(use the mmdet pipeline: lean=False)')
        self.model = model
        self.resize, self.pad = _det_steps(model)
        pre = model.data_preprocessor
        self.mean = pre.mean.detach().cpu().numpy().reshape(1, 3, 1, 1).astype(np.float32)
        self.std = pre.std.detach().cpu().numpy().reshape(1, 3, 1, 1).astype(np.float32)
        self.bgr_to_rgb = bool(getattr(pre, '_channel_conversion', False))
        self.divisor = int(getattr(pre, 'pad_size_divisor', 1))
        self.pad_value = float(getattr(pre, 'pad_value', 0))
        self.backend = backend
        probe = self.prepare([np.zeros((64, 64, 3), np.uint8)])[0]
        import torch
        with torch.no_grad():
            groups = model.bbox_head.forward(model.extract_feat(torch.from_numpy(probe)))
        self.groups = [len(g) for g in groups]
        # mmdet's decoding in numpy where it is reproduced (RTMDet), else the head's own
        why = numpy_decode_support(model.bbox_head)
        self.decoder = PointBoxDecoder(model.bbox_head) \
            if why is None and self.groups == [len(groups[0])] * 2 else None
        names = [f'out{i}' for i in range(sum(self.groups))]
        self.net = backend_net(DetectorNetwork(model), backend, onnx_file, threads, probe,
                                names, True, device, calibration=self.calibration_inputs)

    @property
    def decoding(self) -> str:
        """``'numpy'`` (:class:`PointBoxDecoder`) or ``'torch'`` (``predict_by_feat``)."""
        return 'numpy' if self.decoder is not None else 'torch'

    def calibration_inputs(self, num_images: Optional[int] = None) -> List[np.ndarray]:
        """INT8 calibration batches: toy-world images, day and night, prepared one by one
        (``num_images``, default :data:`CALIB_IMAGES`)."""
        return [self.prepare([img])[0]
                for img, _ in toy_calibration_images(num_images or CALIB_IMAGES)]

    def prepare(self, images):
        """(the network's input batch, per-image metas) of ``images``: the test pipeline's
        resize and pad, in numpy."""
        import mmcv
        arrays, metas = [], []
        for img in images:
            x, meta = img, dict(ori_shape=img.shape[:2])
            sf = (1.0, 1.0)
            t = self.resize
            if t is not None:
                h0, w0 = x.shape[:2]
                interp = t.get('interpolation', 'bilinear')
                if t.get('keep_ratio', False):
                    x = mmcv.imrescale(x, t['scale'], interpolation=interp,
                                       backend=t.get('backend', 'cv2'))
                else:
                    x = mmcv.imresize(x, tuple(t['scale']), interpolation=interp,
                                      backend=t.get('backend', 'cv2'))
                sf = (x.shape[1] / w0 * sf[0], x.shape[0] / h0 * sf[1])
                meta['img_shape'] = x.shape[:2]
            t = self.pad
            if t is not None:
                pad_val = t.get('pad_val', dict(img=0))
                pad_val = pad_val.get('img', 0) if isinstance(pad_val, dict) else pad_val
                if t.get('size') is not None:
                    size = t['size']
                    x = mmcv.impad(x, shape=(size[1], size[0]), pad_val=pad_val)
                elif t.get('size_divisor') is not None:
                    x = mmcv.impad_to_multiple(x, t['size_divisor'], pad_val=pad_val)
                meta['img_shape'] = x.shape[:2]  # mmdet's Pad sets it to the padded shape
            meta.setdefault('img_shape', x.shape[:2])
            meta['scale_factor'] = sf
            arrays.append(x)
            metas.append(meta)
        # DetDataPreprocessor: stack, channel order, normalise, pad to the divisor
        hh = max(a.shape[0] for a in arrays)
        ww = max(a.shape[1] for a in arrays)
        d = self.divisor
        hh, ww = -(-hh // d) * d, -(-ww // d) * d
        batch = np.full((len(arrays), 3, hh, ww), self.pad_value, np.float32)
        for i, a in enumerate(arrays):
            _normalise_into(batch[i, :, :a.shape[0], :a.shape[1]], a, self.mean, self.std,
                            self.bgr_to_rgb)
        for m in metas:
            m['batch_input_shape'] = m['pad_shape'] = (hh, ww)
        return batch, metas

    def __call__(self, images: Sequence[np.ndarray]) -> List[tuple]:
        """Detections of each image, after the head's own score filter and NMS.

        Args:
            images (list[np.ndarray]): ``(H, W, 3)`` uint8 BGR frames.

        Returns:
            list[tuple]: per image ``(bboxes (n, 4), scores (n,), labels (n,))``
            numpy arrays in image pixels.
        """
        batch, metas = self.prepare(images)
        outs = self.net(batch)
        if self.decoder is not None:
            n = self.groups[0]
            return self.decoder(outs[:n], outs[n:], metas)
        import torch
        outs = [torch.from_numpy(np.ascontiguousarray(o)) for o in outs]
        groups, i = [], 0
        for g in self.groups:
            groups.append(outs[i:i + g])
            i += g
        with torch.no_grad():
            res = self.model.bbox_head.predict_by_feat(*groups, batch_img_metas=metas,
                                                       rescale=True)
        return [(r.bboxes.cpu().numpy(), r.scores.cpu().numpy(), r.labels.cpu().numpy())
                for r in res]


# ---------------------------------------------------------------------------
# detection post-processing in numpy
# ---------------------------------------------------------------------------
def _sort_desc(x: np.ndarray, n: Optional[int] = None) -> np.ndarray:
    """Indices of ``x`` by descending value, as torch's ``sort(descending=True)[:n]``.

    mmdet and mmcv order their candidates by torch's sort, which breaks ties
    in an order of its own (not by index). Without ties, any correct sort
    gives that order: numpy's, on the ``n`` best only (``argpartition``).
    Where a tie could change the result (inside the ``n`` best, or across
    the cut), torch's own sort runs, so tied scores (every prior of a
    random-weight head) order as in mmdet.

    Args:
        x (np.ndarray): ``(m,)`` float32 scores.
        n (int, optional): Keep the first ``n`` (Python slice semantics, so
            ``-1`` drops the last, as mmdet's ``min(nms_pre, valid)`` does).
    """
    m = len(x)
    k = len(range(m)[:n]) if n is not None else m
    if k == 0:
        return np.zeros(0, np.int64)
    neg = -x
    if k < m:
        part = np.argpartition(neg, k - 1)[:k]
        rest = np.ones(m, bool)
        rest[part] = False
        tie = (neg[rest] == neg[part].max()).any()
    else:
        part, tie = np.arange(m), False
    if not tie:
        order = part[np.argsort(neg[part], kind='stable')]
        v = neg[order]
        if not (v[1:] == v[:-1]).any():
            return order
    import torch
    return torch.sort(torch.from_numpy(np.ascontiguousarray(x)), descending=True)[1].numpy()[:k]


# from this many boxes on, mmcv's compiled kernel runs (where it is built): the numpy
# loop makes one vectorised pass per kept box, which costs more than the C++ loop
# once hundreds are kept (benchmarks/bench_detector.py, mmdet's default test_cfg)
NMS_KERNEL_FROM = 256


def _mmcv_nms():
    try:
        from mmcv.ops import nms as mmcv_nms
        from mmcv.utils import ext_loader
        ext_loader.load_ext('_ext', ['nms'])
    except Exception:  # mmcv-lite, or no compiled ops: the numpy loop
        return None
    return mmcv_nms


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float,
        offset: int = 0, kernel: str = 'auto') -> np.ndarray:
    """Greedy NMS, as mmcv's CPU kernel (``mmcv.ops.nms``) computes it.

    Args:
        boxes (np.ndarray): ``(n, 4)`` float32 xyxy.
        scores (np.ndarray): ``(n,)`` float32.
        iou_threshold (float): A box whose IoU with a kept one is above it goes.
        offset (int): 0 or 1, added to widths and heights (mmcv's ``offset``).
        kernel (str): ``'numpy'`` (a vectorised pass per kept box), ``'mmcv'``
            (mmcv's compiled kernel, which mmdet calls) or ``'auto'``: mmcv's
            from :data:`NMS_KERNEL_FROM` boxes on, where it is built.

    Returns:
        np.ndarray: ``(m,)`` int64 indices of the kept boxes, highest score first.
    """
    if kernel not in ('auto', 'numpy', 'mmcv'):
        raise ValueError(f"kernel must be 'auto', 'numpy' or 'mmcv', got {kernel!r}")
    if kernel == 'mmcv' or (kernel == 'auto' and len(boxes) >= NMS_KERNEL_FROM):
        compiled = _mmcv_nms()
        if compiled is not None:
            _, keep = compiled(np.ascontiguousarray(boxes, np.float32),
                               np.ascontiguousarray(scores, np.float32),
                               float(iou_threshold), offset=int(offset))
            return np.asarray(keep, np.int64)
        if kernel == 'mmcv':
            raise InputError("nms kernel 'mmcv' needs mmcv's compiled ops")
    boxes = np.asarray(boxes, np.float32)
    x1, y1, x2, y2 = boxes.T
    off = np.float32(offset)
    areas = (x2 - x1 + off) * (y2 - y1 + off)
    order = _sort_desc(np.asarray(scores, np.float32))
    thr = np.float32(iou_threshold)
    zero = np.float32(0)
    if len(order) <= 128:
        # few boxes: every pair's overlap at once (the same float32 arithmetic), then
        # the greedy pass over plain booleans
        bx1, by1, bx2, by2, ba = x1[order], y1[order], x2[order], y2[order], areas[order]
        w = np.maximum(zero, np.minimum(bx2[:, None], bx2) - np.maximum(bx1[:, None], bx1) + off)
        h = np.maximum(zero, np.minimum(by2[:, None], by2) - np.maximum(by1[:, None], by1) + off)
        inter = w * h
        gone = inter / (ba[:, None] + ba - inter) > thr
        alive = np.ones(len(order), bool)
        kept = []
        for i in range(len(order)):
            if alive[i]:
                kept.append(i)
                alive &= ~gone[i]
        return order[np.asarray(kept, np.int64)] if kept else np.zeros(0, np.int64)
    keep = []
    # one vectorised pass per kept box: the loop runs len(keep) times, not len(boxes)
    while order.size:
        i, rest = order[0], order[1:]
        keep.append(i)
        w = np.maximum(zero, np.minimum(x2[i], x2[rest]) - np.maximum(x1[i], x1[rest]) + off)
        h = np.maximum(zero, np.minimum(y2[i], y2[rest]) - np.maximum(y1[i], y1[rest]) + off)
        inter = w * h
        order = rest[~(inter / (areas[i] + areas[rest] - inter) > thr)]
    return np.asarray(keep, np.int64)


def batched_nms(boxes: np.ndarray, scores: np.ndarray, labels: np.ndarray,
                iou_threshold: float, offset: int = 0, kernel: str = 'auto') -> np.ndarray:
    """Per-class NMS by mmcv's ``batched_nms`` offset trick (no ``split_thr`` branch).

    Each class's boxes are shifted by ``label * (max coordinate + 1)``, in
    float32 as mmcv does, so boxes of different classes never overlap.

    Returns:
        np.ndarray: kept indices, highest score first.
    """
    if not len(boxes):
        return np.zeros(0, np.int64)
    boxes = np.asarray(boxes, np.float32)
    shift = labels.astype(np.float32) * (boxes.max() + np.float32(1))
    return nms(boxes + shift[:, None], scores, iou_threshold, offset, kernel)


def numpy_decode_support(head) -> Optional[str]:
    """None when :class:`PointBoxDecoder` reproduces ``head.predict_by_feat``, else why not.

    It covers mmdet's base dense-head decoding with point priors, distance
    boxes, sigmoid class scores, no score factors and plain NMS: RTMDet's
    heads (``RTMDetHead``, ``RTMDetSepBNHead``).
    """
    from mmdet.models.dense_heads.base_dense_head import BaseDenseHead
    cls = type(head)
    for name in ('predict_by_feat', '_predict_by_feat_single', '_bbox_post_process'):
        if getattr(cls, name, None) is not getattr(BaseDenseHead, name):
            return f'{cls.__name__} overrides {name}'
    if type(head.bbox_coder).__name__ != 'DistancePointBBoxCoder':
        return f'its box coder is {type(head.bbox_coder).__name__}'
    if type(head.prior_generator).__name__ != 'MlvlPointGenerator':
        return f'its prior generator is {type(head.prior_generator).__name__}'
    if not getattr(head, 'use_sigmoid_cls', False) or \
            getattr(head.loss_cls, 'custom_cls_channels', False):
        return 'its class scores are not plain sigmoids'
    cfg = head.test_cfg or {}
    nms_cfg = dict(cfg.get('nms') or {})
    if not nms_cfg or nms_cfg.get('type', 'nms') != 'nms' or \
            set(nms_cfg) - {'type', 'iou_threshold', 'split_thr', 'offset'}:
        return f'its test NMS is {nms_cfg or None}, not plain nms'
    return None


class PointBoxDecoder:
    """mmdet's ``predict_by_feat`` for point-prior distance heads (RTMDet), in numpy.

    The same steps as ``BaseDenseHead._predict_by_feat_single`` and
    ``_bbox_post_process``: per level, the sigmoid scores above
    ``score_thr``, the ``nms_pre`` best (over classes and priors); distances
    to boxes around the grid points, clipped to the input; back to the image
    by the scale factor; boxes no larger than ``min_bbox_size`` dropped;
    per-class NMS; the ``max_per_img`` best. The sigmoid is computed only
    for the logits above ``logit(score_thr)`` (less a margin), not all
    ``classes x priors``. The sigmoid is torch's own on those few values
    (equal float32 scores where mmdet has them), and the sorts are numpy's
    unless scores tie, where torch's order decides in mmdet (:func:`_sort_desc`).

    Args:
        head: the detector's ``bbox_head`` (:func:`numpy_decode_support` is None).
    """

    def __init__(self, head):
        why = numpy_decode_support(head)
        if why is not None:
            raise InputError(f'the numpy box decoder cannot run this head: {why}')
        cfg = head.test_cfg
        self.score_thr = float(cfg.get('score_thr', 0))
        self.nms_pre = int(cfg.get('nms_pre', -1))
        self.min_bbox_size = float(cfg.get('min_bbox_size', -1))
        self.iou_threshold = float(cfg.nms.get('iou_threshold'))
        self.nms_offset = int(cfg.nms.get('offset', 0))
        self.split_thr = int(cfg.nms.get('split_thr', 10000))
        self.max_per_img = cfg.get('max_per_img')
        self.strides = [tuple(s) for s in head.prior_generator.strides]
        self.prior_offset = float(head.prior_generator.offset)
        self.clip = bool(getattr(head.bbox_coder, 'clip_border', True))
        if 0 < self.score_thr < 1:
            # scores above score_thr have logits above this; the margin covers
            # float32 rounding of the sigmoid near the threshold
            self.logit_thr = float(np.log(self.score_thr / (1 - self.score_thr))) - 1e-3
        else:
            self.logit_thr = -np.inf
        self._priors = {}

    def priors(self, level: int, h: int, w: int) -> np.ndarray:
        """``(h * w, 2)`` float32 grid points of a level, row-major (MlvlPointGenerator)."""
        key = (level, h, w)
        if key not in self._priors:
            sw, sh = self.strides[level]
            xs = ((np.arange(w) + self.prior_offset) * sw).astype(np.float32)
            ys = ((np.arange(h) + self.prior_offset) * sh).astype(np.float32)
            xx, yy = np.meshgrid(xs, ys)
            self._priors[key] = np.stack([xx.ravel(), yy.ravel()], -1)
        return self._priors[key]

    def _level(self, cls: np.ndarray, reg: np.ndarray, level: int):
        c, h, w = cls.shape
        logits = cls.reshape(c, h * w)
        # (prior, class) pairs in the row-major order of mmdet's (H*W, C) scores: found
        # in the contiguous (C, H*W) logits (a nonzero of the transposed view walks it
        # column by column, ~4x slower), then put in (prior, class) order
        k, p = np.divmod(np.flatnonzero(logits > self.logit_thr), h * w)
        order = np.argsort(p * c + k, kind='stable')
        p, k = p[order], k[order]
        import torch
        s = torch.from_numpy(np.ascontiguousarray(logits[k, p], np.float32)).sigmoid().numpy()
        ok = s > np.float32(self.score_thr)
        p, k, s = p[ok], k[ok], s[ok]
        n = min(self.nms_pre, len(s))  # mmdet's min(topk, valid): -1 drops the last
        part = _sort_desc(s, n)
        p, k, s = p[part], k[part], s[part]
        pts = self.priors(level, h, w)[p]
        d = reg.reshape(4, h * w)[:, p].T.astype(np.float32)
        return pts, d, s, k

    def __call__(self, cls_scores: Sequence[np.ndarray], bbox_preds: Sequence[np.ndarray],
                 metas: Sequence[dict]) -> List[tuple]:
        """Detections of each image of the batch.

        Args:
            cls_scores (list[np.ndarray]): per level ``(B, C, H_l, W_l)`` logits.
            bbox_preds (list[np.ndarray]): per level ``(B, 4, H_l, W_l)`` distances.
            metas (list[dict]): per image ``img_shape`` and ``scale_factor``.

        Returns:
            list[tuple]: per image ``(bboxes (n, 4) float32, scores (n,) float32,
            labels (n,) int64)`` in image pixels, highest score first.
        """
        out = []
        for b, meta in enumerate(metas):
            parts = [self._level(c[b], r[b], i)
                     for i, (c, r) in enumerate(zip(cls_scores, bbox_preds))]
            pts, d, s, k = (np.concatenate(x) for x in zip(*parts))
            boxes = np.concatenate([pts - d[:, :2], pts + d[:, 2:]], 1)
            if self.clip:
                hh, ww = meta['img_shape'][:2]
                np.clip(boxes[:, 0::2], 0, ww, out=boxes[:, 0::2])
                np.clip(boxes[:, 1::2], 0, hh, out=boxes[:, 1::2])
            sx, sy = meta['scale_factor']
            # scale_boxes multiplies by the float32 reciprocal
            boxes *= np.array([1 / sx, 1 / sy] * 2, np.float32)
            if self.min_bbox_size >= 0:
                keep = ((boxes[:, 2] - boxes[:, 0] > self.min_bbox_size)
                        & (boxes[:, 3] - boxes[:, 1] > self.min_bbox_size))
                boxes, s, k = boxes[keep], s[keep], k[keep]
            if len(boxes):
                if len(boxes) < self.split_thr:
                    keep = batched_nms(boxes, s, k, self.iou_threshold, self.nms_offset)
                else:  # mmcv's split branch: each class on its own, then by score
                    keep = np.concatenate([np.flatnonzero(k == c)[
                        nms(boxes[k == c], s[k == c], self.iou_threshold, self.nms_offset)]
                        for c in np.unique(k)])
                    keep = np.sort(keep)
                    keep = keep[_sort_desc(s[keep])]
                keep = keep[:self.max_per_img]
                boxes, s, k = boxes[keep], s[keep], k[keep]
            out.append((boxes, s, k.astype(np.int64)))
        return out
