"""The lean per-frame path: detector and pose pre- and post-processing in numpy, batched.

mmengine's per-sample pipeline (``Compose`` of dict transforms, data samples,
``pseudo_collate``, the data preprocessor) costs more per frame than a small
network does on a CPU (docs/benchmarks.md). Online, these classes do the same
arithmetic directly:

* :class:`LeanDetector`: the test pipeline's ``Resize`` (``mmcv.imrescale`` /
  ``imresize``) and ``Pad`` (``mmcv.impad``), the data preprocessor's channel
  order and normalisation in numpy, the network on a back-end
  (:mod:`.backends`), and the head's own ``predict_by_feat`` for scores, box
  decoding, NMS and rescaling.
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
from ..utils.pipelines import model_test_pipeline
from .backends import OnnxNet, TorchNet, check_backend, export_onnx

__all__ = ['LeanDetector', 'LeanTopdownPose', 'PoseNetwork', 'DetectorNetwork',
           'sikr_decode', 'lean_pose_support', 'lean_detector_support']


def _type(t) -> str:
    return str(t.get('type', '')).split('.')[-1]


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


def _backend_net(module, backend, onnx_file, threads, example, names, dynamic_hw, device):
    check_backend(backend)
    if backend == 'torch':
        return TorchNet(module, device)
    if device != 'cpu':
        raise ValueError(f"backend 'onnxruntime' runs on the CPU here, got device {device!r}")
    if onnx_file is None:
        import os
        import tempfile
        # The session holds the graph in memory once built, so the exported file is
        # removed at once: no directory is left behind by a killed run or a worker.
        with tempfile.TemporaryDirectory(prefix='lowlight_mm_onnx_') as d:
            return OnnxNet(export_onnx(module, example, os.path.join(d, 'net.onnx'), names,
                                       dynamic_hw=dynamic_hw), threads)
    return OnnxNet(onnx_file, threads)


# ---------------------------------------------------------------------------
# pose
# ---------------------------------------------------------------------------
def lean_pose_support(model) -> Optional[str]:
    """None when :class:`LeanTopdownPose` reproduces ``model``'s test path, else why not."""
    pipeline = model_test_pipeline(model.cfg)
    types = [_type(t) for t in pipeline]
    for t in types:
        if t not in ('LoadImage', 'GetBBoxCenterScale', 'TopdownAffine', 'PackPoseInputs'):
            return f'its test pipeline has {t}, which the lean path does not reproduce'
    if 'TopdownAffine' not in types:
        return 'its test pipeline has no TopdownAffine'
    affine = next(t for t in pipeline if _type(t) == 'TopdownAffine')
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
        cs = next((t for t in pipeline if _type(t) == 'GetBBoxCenterScale'), {})
        affine = next(t for t in pipeline if _type(t) == 'TopdownAffine')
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
        self.net = _backend_net(PoseNetwork(model), backend, onnx_file, threads,
                                np.zeros((1, 3, h, w), np.float32), ['logits'], False, device)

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
        from mmpose.structures.bbox import bbox_xyxy2cs, get_warp_matrix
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
            for cj, sj in zip(c, s):
                mat = get_warp_matrix(cj, sj, 0., output_size=(w, h))
                cv2.warpAffine(img, mat, (w, h), dst=out[i], flags=cv2.INTER_LINEAR)
                centers[i], scales[i] = cj, sj
                i += 1
        return out, centers, scales

    def _normalise(self, crops: np.ndarray) -> np.ndarray:
        x = crops[..., ::-1] if self.bgr_to_rgb else crops
        x = x.transpose(0, 3, 1, 2).astype(np.float32)
        return (x - self.mean) / self.std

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
    from mmdet.utils import get_test_pipeline_cfg
    steps = []
    for t in get_test_pipeline_cfg(model.cfg):
        kind = _type(t)
        if kind.startswith('LoadImage') or kind in ('LoadAnnotations', 'PackDetInputs'):
            continue
        if kind not in ('Resize', 'Pad'):
            raise InputError(f'the lean detector path cannot run this model: its test '
                             f'pipeline has {kind} (use the mmdet pipeline: lean=False)')
        steps.append(dict(t))
    return steps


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
        self.steps = _det_steps(model)
        pre = model.data_preprocessor
        self.mean = pre.mean.detach().cpu().numpy().reshape(1, 3, 1, 1).astype(np.float32)
        self.std = pre.std.detach().cpu().numpy().reshape(1, 3, 1, 1).astype(np.float32)
        self.bgr_to_rgb = bool(getattr(pre, '_channel_conversion', False))
        self.divisor = int(getattr(pre, 'pad_size_divisor', 1))
        self.pad_value = float(getattr(pre, 'pad_value', 0))
        self.backend = backend
        probe = self._prepare([np.zeros((64, 64, 3), np.uint8)])[0]
        import torch
        with torch.no_grad():
            groups = model.bbox_head.forward(model.extract_feat(torch.from_numpy(probe)))
        self.groups = [len(g) for g in groups]
        names = [f'out{i}' for i in range(sum(self.groups))]
        self.net = _backend_net(DetectorNetwork(model), backend, onnx_file, threads, probe,
                                names, True, device)

    def _prepare(self, images):
        import mmcv
        arrays, metas = [], []
        for img in images:
            x, meta = img, dict(ori_shape=img.shape[:2])
            sf = (1.0, 1.0)
            for t in self.steps:
                if _type(t) == 'Resize':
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
                else:  # Pad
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
            a = a[..., ::-1] if self.bgr_to_rgb else a
            batch[i, :, :a.shape[0], :a.shape[1]] = \
                (a.transpose(2, 0, 1).astype(np.float32) - self.mean[0]) / self.std[0]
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
        import torch
        batch, metas = self._prepare(images)
        outs = [torch.from_numpy(np.ascontiguousarray(o)) for o in self.net(batch)]
        groups, i = [], 0
        for g in self.groups:
            groups.append(outs[i:i + g])
            i += g
        with torch.no_grad():
            res = self.model.bbox_head.predict_by_feat(*groups, batch_img_metas=metas,
                                                       rescale=True)
        return [(r.bboxes.cpu().numpy(), r.scores.cpu().numpy(), r.labels.cpu().numpy())
                for r in res]


def export_network(kind: str, config, checkpoint: Optional[str], out: str,
                   check: bool = True) -> float:
    """Export the network of a pose model or detector to ONNX, as the lean path runs it.

    Args:
        kind (str): ``'pose'`` (a top-down mmpose model) or ``'det'`` (an mmdet
            one-stage detector).
        config: Its config path (``pkg::`` names allowed) or Config.
        checkpoint (str, optional): Its weights.
        out (str): The ``.onnx`` file, written atomically.
        check (bool): Run ONNX Runtime on the example input and compare.

    Returns:
        float: max ``|onnxruntime - torch|`` over the outputs on a random
        input (nan when ``check`` is off).
    """
    import os.path as osp

    from .inference import init_upstream
    if kind not in ('pose', 'det'):
        raise InputError(f"kind must be 'pose' or 'det', got {kind!r}")
    for path in [config if isinstance(config, str) else None, checkpoint]:
        if path and '::' not in path and not osp.isfile(path):
            raise InputError(f'{path}: no such file')
    rng = np.random.default_rng(0)
    if kind == 'pose':
        from mmpose.apis import init_model
        model = init_upstream(init_model, config, checkpoint, device='cpu').eval()
        why = lean_pose_support(model)
        if why is not None:
            raise InputError(f'{config}: the lean pose path cannot run it: {why}')
        affine = next(t for t in model_test_pipeline(model.cfg)
                      if _type(t) == 'TopdownAffine')
        w, h = (int(v) for v in affine['input_size'])
        example = rng.standard_normal((2, 3, h, w)).astype(np.float32)
        module, names, dyn = PoseNetwork(model), ['logits'], False
    else:
        from mmdet.apis import init_detector
        model = init_upstream(init_detector, config, checkpoint, device='cpu').eval()
        lean = LeanDetector(model)  # checks the pipeline, and knows the input size
        example, _ = lean._prepare([np.zeros((480, 640, 3), np.uint8)])
        example = example + rng.standard_normal(example.shape).astype(np.float32)
        module, names, dyn = DetectorNetwork(model), \
            [f'out{i}' for i in range(sum(lean.groups))], True
    export_onnx(module, example, out, names, dynamic_hw=dyn)
    if not check:
        return float('nan')
    ref = TorchNet(module)(example)
    got = OnnxNet(out)(example)
    return max(float(np.abs(a - b).max()) for a, b in zip(got, ref))
