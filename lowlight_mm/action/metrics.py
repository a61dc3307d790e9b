"""Top-1, mean class accuracy, per-class accuracy and the confusion matrix in one metric.

:class:`PerClassAccMetric` is a drop-in for mmaction2's ``AccMetric`` on
single-label data (``acc/top1`` and ``acc/mean1`` mean the same) that also
reports each class's accuracy and the confusion matrix, with the class names
of the dataset's ``metainfo['classes']``. :class:`ConfusionFigureHook` draws
that matrix as a PNG in the work dir. The numbers come from
:func:`lowlight_mm.evaluation.classification.classification_report`.
"""
import os.path as osp
from typing import List, Optional, Sequence

import numpy as np
from mmengine.evaluator import BaseMetric
from mmengine.hooks import Hook
from mmaction.registry import HOOKS, METRICS

from ..evaluation.classification import classification_report

__all__ = ['PerClassAccMetric', 'ConfusionFigureHook', 'class_key']


def class_key(name: str) -> str:
    """A class name as a metric-key segment: ``'sit down'`` -> ``'sit_down'``."""
    return '_'.join(str(name).split())


@METRICS.register_module()
class PerClassAccMetric(BaseMetric):
    """Accuracy overall, per class, and the confusion matrix.

    Keys (with the default prefix ``acc``):

    * ``acc/top1``: fraction of clips whose argmax score is their label;
    * ``acc/mean1``: mean over classes (with clips) of the class accuracy;
    * ``acc/class/<name>``: accuracy (recall) of each class, spaces in the
      name become ``_``;
    * ``acc/confusion``: the (K, K) counts as nested lists, row = true class,
      column = predicted class;
    * ``acc/classes``: the K class names, in label order;
    * ``acc/num_clips``.

    Args:
        classes (Sequence[str], optional): class names; default: the
            dataset's ``metainfo['classes']``, else '0'..'K-1'.
        collect_device (str): see ``BaseMetric``.
        prefix (str, optional): key prefix; default ``acc``.
        collect_dir (str, optional): where ranks gather their results in a
            distributed CPU run (``BaseMetric``; mmengine's default is
            ``./.dist_test`` in the working directory, which it leaves there).
    """
    default_prefix: Optional[str] = 'acc'

    def __init__(self, classes: Optional[Sequence[str]] = None, collect_device: str = 'cpu',
                 prefix: Optional[str] = None, collect_dir: Optional[str] = None) -> None:
        super().__init__(collect_device=collect_device, prefix=prefix, collect_dir=collect_dir)
        self.classes = None if classes is None else [str(c) for c in classes]

    def process(self, data_batch, data_samples: Sequence[dict]) -> None:
        """Keep each clip's label and score vector.

        Args:
            data_batch: unused.
            data_samples (Sequence[dict]): predictions with ``pred_score`` (K,)
                and ``gt_label``.
        """
        for s in data_samples:
            score = s['pred_score']
            score = score.detach().cpu().numpy() if hasattr(score, 'detach') else np.asarray(
                score)
            label = s['gt_label']
            label = int(label.item() if hasattr(label, 'item') else np.asarray(label).item())
            self.results.append(dict(label=label, score=score.astype(np.float64)))

    def _names(self, k: int) -> List[str]:
        names = self.classes
        if names is None and self.dataset_meta is not None:
            names = self.dataset_meta.get('classes')
        if names is None:
            return [str(i) for i in range(k)]
        names = [str(n) for n in names]
        if len(names) != k:
            raise ValueError(f'PerClassAccMetric: {len(names)} class names for scores of '
                             f'{k} classes')
        return names

    def compute_metrics(self, results: List[dict]) -> dict:
        """Compute the metrics from the processed clips."""
        scores = np.stack([r['score'] for r in results])
        labels = np.array([r['label'] for r in results])
        k = scores.shape[1]
        names = self._names(k)
        rep = classification_report(labels, scores.argmax(axis=1), k, names)
        out = dict(top1=rep['top1'], mean1=rep['mean_class'])
        for name in names:
            out[f'class/{class_key(name)}'] = rep['per_class'][name]
        out['confusion'] = rep['confusion'].tolist()  # lists: JSON-able, logged as info
        out['classes'] = names
        out['num_clips'] = rep['num_clips']
        return out


@HOOKS.register_module()
class ConfusionFigureHook(Hook):
    """Draw every ``<prefix>/confusion`` metric as a PNG in the work dir.

    After a test (or validation) epoch, for each metric key ending in
    ``/confusion`` (as :class:`PerClassAccMetric` writes), the row-normalised
    matrix in percent with its ``<prefix>/classes`` names goes to
    ``<work_dir>/<out_name>`` (``{mode}`` and ``{prefix}`` are filled in).

    Args:
        out_name (str): file name pattern; default ``confusion_{mode}.png``
            (one prefix) or ``confusion_{prefix}_{mode}.png`` (several).
        title (str, optional): figure title; default the config's file name.
        val (bool): also after validation epochs.
    """
    priority = 'LOW'

    def __init__(self, out_name: Optional[str] = None, title: Optional[str] = None,
                 val: bool = False) -> None:
        self.out_name = out_name
        self.title = title
        self.val = val

    def _draw(self, runner, metrics, mode):
        from ..evaluation.confusion import plot_confusion
        if not metrics or runner.rank != 0:
            return
        keys = [k for k in metrics if k.endswith('/confusion') or k == 'confusion']
        for key in keys:
            prefix = key[:-len('confusion')].rstrip('/')
            names = metrics.get(f'{prefix}/classes' if prefix else 'classes')
            m = np.asarray(metrics[key])
            if names is None:
                names = [str(i) for i in range(len(m))]
            pattern = self.out_name or ('confusion_{mode}.png' if len(keys) == 1
                                        else 'confusion_{prefix}_{mode}.png')
            out = osp.join(runner.work_dir, pattern.format(mode=mode,
                                                            prefix=prefix.replace('/', '_')))
            title = self.title or osp.splitext(osp.basename(runner.cfg.filename or ''))[0]
            plot_confusion(m, names, out, title=title)
            runner.logger.info(f'confusion matrix ({mode}, {key}) drawn in {out}')

    def after_test_epoch(self, runner, metrics=None) -> None:
        self._draw(runner, metrics, 'test')

    def after_val_epoch(self, runner, metrics=None) -> None:
        if self.val:
            self._draw(runner, metrics, 'val')
