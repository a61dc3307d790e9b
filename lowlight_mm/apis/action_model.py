"""An MMAction2 skeleton recogniser over tracks' windows, with its test pipeline and class names.

The windows go through the recogniser's own test pipeline and data
preprocessor; the network (backbone and classification head) runs on torch
(``model.test_step``) or, exported once at start-up, on ONNX Runtime
(``backend='onnxruntime'``, the online path's default with the ONNX
back-ends), and the head's own ``average_clip`` turns its scores into
probabilities either way.
"""
import copy
from typing import List, Optional, Sequence

import numpy as np

from ..utils.pipelines import find_pipeline, find_transform
from .inference import init_upstream

__all__ = ['ActionModel', 'recognizer_network', 'checkpoint_classes']

ACTION_BACKENDS = ('torch', 'onnxruntime')


def checkpoint_classes(checkpoint: Optional[str]) -> Optional[List[str]]:
    """``meta['dataset_meta']['classes']`` of a checkpoint file, or None where it has none.

    mmengine's Runner saves the training dataset's ``metainfo`` there;
    ``publish_model.py --classes`` writes it into a published checkpoint.
    """
    if checkpoint is None:
        return None
    from ..checkpoint import load_checkpoint_file
    ckpt = load_checkpoint_file(checkpoint)
    meta = ckpt.get('meta') if isinstance(ckpt, dict) else None
    classes = ((meta or {}).get('dataset_meta') or {}).get('classes')
    return None if classes is None else [str(c) for c in classes]


def _test_pipeline(model) -> list:
    try:
        return copy.deepcopy(list(find_pipeline(model.cfg.test_dataloader.dataset)[1]))
    except KeyError:
        raise KeyError('the recogniser config has no test_dataloader.dataset.pipeline') from None


def _describe(spec) -> str:
    if isinstance(spec, dict):
        return ', '.join(f'{k}={v}' for k, v in spec.items())
    return repr(spec)


def recognizer_network(model):
    """Backbone and classification head of a GCN recogniser as one module:
    ``(N, clips, M, T, V, C)`` in, ``(N * clips, classes)`` head scores out (what
    ``RecognizerGCN.extract_feat(stage='head')`` computes)."""
    import torch.nn as nn

    class RecognizerNetwork(nn.Module):
        def __init__(self, m):
            super().__init__()
            self.m = m

        def forward(self, x):
            n, c = x.shape[:2]
            return self.m.cls_head(self.m.backbone(x.reshape((n * c,) + x.shape[2:])))
    return RecognizerNetwork(model).eval()


class ActionModel:
    """An MMAction2 skeleton recogniser over one person's window, several at once.

    Args:
        model: An ``nn.Module`` from ``mmaction.apis.init_recognizer``, or a
            ``(config, checkpoint)`` pair.
        thresholds: None (the config's own pipeline), a float, a thresholds
            JSON path (``fit_threshold.py``) or a ``KeypointScoreFilter``
            threshold dict. A given threshold replaces the threshold of the
            pipeline's ``KeypointScoreFilter`` (the shipped configs hold one at
            0, no filter), or adds a filter after ``PreNormalize2D`` when the
            pipeline has none. :attr:`filter_note` says which is in force.
        device (str): Torch device for a model built here.
        backend (str): ``'torch'`` (``model.test_step``) or ``'onnxruntime'``:
            the backbone and head exported to ONNX at start-up and run by ONNX
            Runtime on the CPU, the same pipeline, data preprocessor and
            ``average_clip`` around it (a GCN recogniser, ``RecognizerGCN``).
        threads (int, optional): ONNX Runtime intra-op threads.

    Attributes:
        classes (list[str] | None): The class names the checkpoint carries
            (``meta['dataset_meta']['classes']``; a module given: its
            ``dataset_meta``), or None.
    """

    def __init__(self, model, thresholds=None, device: str = 'cpu', backend: str = 'torch',
                 threads: Optional[int] = None):
        import torch.nn as nn
        from mmengine.dataset import Compose
        from mmengine.registry import DefaultScope
        source = 'the recogniser'
        if not isinstance(model, nn.Module):
            from mmaction.apis import init_recognizer
            config, checkpoint = model
            source = str(config)
            model = init_upstream(init_recognizer, config, checkpoint, device=device)
            # init_recognizer leaves the checkpoint's meta behind (mmpose's
            # init_model keeps it as dataset_meta): kept the same way here
            classes = checkpoint_classes(checkpoint)
            if classes is not None:
                model.dataset_meta = dict(classes=classes)
        self.model = model.eval()
        meta = getattr(model, 'dataset_meta', None) or {}
        self.classes = None if meta.get('classes') is None else \
            [str(c) for c in meta['classes']]
        pipeline = _test_pipeline(self.model)
        at = find_transform(pipeline, 'KeypointScoreFilter')
        if thresholds is not None:
            spec = dict(file=thresholds) if isinstance(thresholds, str) else thresholds
            given = f'threshold {_describe(spec)} (given)'
            if at is not None:
                old = pipeline[at].get('threshold')
                pipeline[at] = dict(pipeline[at], threshold=spec)
                self.filter_note = f'keypoint filter: {given}, replacing the config\'s ' \
                                   f'{_describe(old)} ({source})'
            else:
                pre = find_transform(pipeline, 'PreNormalize2D')
                pipeline.insert(0 if pre is None else pre + 1,
                                dict(type='KeypointScoreFilter', threshold=spec))
                self.filter_note = f'keypoint filter: {given}, added after PreNormalize2D'
        elif at is not None:
            self.filter_note = (f'keypoint filter: the config\'s threshold '
                                f'{_describe(pipeline[at].get("threshold"))} ({source})')
        else:
            self.filter_note = f'keypoint filter: none (no threshold given; {source} has none)'
        self.pipeline_cfg = pipeline
        with DefaultScope.overwrite_default_scope(self.model.cfg.get('default_scope',
                                                                     'mmaction')):
            self.pipeline = Compose(pipeline)
        if backend not in ACTION_BACKENDS:
            raise ValueError(f'the action backend must be one of {ACTION_BACKENDS}, '
                             f'got {backend!r}')
        self.backend = backend
        self.net, self.net_shape = None, None
        if backend == 'onnxruntime':
            self.net, self.net_shape = self._export(threads)

    def _items(self, windows, img_shape) -> list:
        h, w = int(img_shape[0]), int(img_shape[1])
        return [self.pipeline(dict(
            frame_dir='', label=-1, img_shape=(h, w), original_shape=(h, w),
            start_index=0, modality='Pose', total_frames=int(kp.shape[1]),
            # copies: PreNormalize2D normalises in place, and the caller's
            # arrays must come back as they went in
            keypoint=np.array(kp, np.float32), keypoint_score=np.array(sc, np.float32)))
            for kp, sc in windows]

    def _export(self, threads):
        """The network on ONNX Runtime, and the input shape (past the batch) it was exported at."""
        if type(self.model).__name__ != 'RecognizerGCN':
            raise ValueError(f"the action backend 'onnxruntime' runs a RecognizerGCN, "
                             f'not a {type(self.model).__name__}')
        if next(self.model.parameters()).device.type != 'cpu':
            raise ValueError("the action backend 'onnxruntime' runs on the CPU")
        pre = self.model.data_preprocessor
        if type(pre).__name__ != 'ActionDataPreprocessor' or pre.to_rgb or \
                pre._enable_normalize:
            raise ValueError("the action backend 'onnxruntime' stacks the pipeline's inputs "
                             'as they are: the data preprocessor must not normalise or '
                             'reorder them')
        from mmaction.models.heads.base import BaseHead
        head = type(self.model.cls_head)
        if any(getattr(head, f) is not getattr(BaseHead, f)
               for f in ('predict', 'predict_by_feat', 'average_clip')):
            raise ValueError(f"the action backend 'onnxruntime' averages clips as mmaction's "
                             f'BaseHead does; {head.__name__} overrides it')
        if self.model.cls_head.average_clips not in ('prob', 'score'):
            raise ValueError("the action backend 'onnxruntime' averages clips by 'prob' or "
                             f"'score', not {self.model.cls_head.average_clips!r}")
        from .lean import backend_net
        # a probe window of one person: its pipeline output gives the network's input shape
        # (UniformSampleFrames fixes T; FormatGCNInput pads to its num_person)
        v = int(getattr(self.model.backbone.graph, 'num_node', 17))
        n = 48
        probe = [(np.zeros((1, n, v, 2), np.float32), np.ones((1, n, v), np.float32))]
        example = np.asarray(self._items(probe, (64, 64))[0]['inputs'], np.float32)[None]
        net = backend_net(recognizer_network(self.model), 'onnxruntime', None, threads,
                           example, ['scores'], False, 'cpu')
        return net, tuple(example.shape[1:])

    @property
    def num_outputs(self) -> int:
        """Scores per window: the head's classes, or its class subset's size."""
        head = self.model.cls_head
        subset = getattr(head, 'class_subset', None)
        return len(subset) if subset is not None else int(head.num_classes)

    def __call__(self, windows: Sequence[tuple], img_shape) -> np.ndarray:
        """Class scores of each window.

        Args:
            windows (list[tuple]): ``(keypoint (M, T, V, 2), keypoint_score
                (M, T, V))`` float32 arrays.
            img_shape (tuple): ``(h, w)`` of the frames.

        Returns:
            np.ndarray: ``(len(windows), num_outputs)`` scores (the model's
            softmax, averaged over its test clips).
        """
        import torch
        from mmengine.dataset import pseudo_collate
        if not windows:
            return np.zeros((0, 0), np.float32)
        items = self._items(windows, img_shape)
        if self.net is not None:
            x = np.stack([np.asarray(it['inputs'], np.float32) for it in items])
            if tuple(x.shape[1:]) == self.net_shape:
                scores = self.net(x)[0]
                # BaseHead.average_clip over each window's clips, in numpy
                scores = scores.reshape(len(items), -1, scores.shape[-1])
                if self.model.cls_head.average_clips == 'prob':
                    e = np.exp(scores - scores.max(-1, keepdims=True))
                    scores = e / e.sum(-1, keepdims=True)
                return scores.mean(1).astype(np.float32)
            # a pipeline without a fixed clip length: not the shape exported
        with torch.no_grad():
            out = self.model.test_step(pseudo_collate(items))
        return np.stack([o.pred_score.cpu().numpy() for o in out]).astype(np.float32)
