"""A GCN head that answers among a subset of the classes it was trained on.

The NTU-60 ST-GCN is tested on ARID-5 without retraining: its 60-way logits
are cut down to the five shared classes, in ARID-5 order, before the clip
average and the argmax. The checkpoint's ``cls_head.fc`` keeps its 60 rows,
so the published weights load unchanged.
"""
from typing import Sequence

import torch
from mmaction.models.heads import GCNHead
from mmaction.registry import MODELS

__all__ = ['ClassSubsetGCNHead']


@MODELS.register_module()
class ClassSubsetGCNHead(GCNHead):
    """:class:`GCNHead` whose outputs are the logits of ``class_subset`` only.

    Output ``j`` is the full head's logit ``class_subset[j]``, so labels,
    scores and predictions are in the subset's order; the softmax and the
    average over clips (``average_clips='prob'``) run over the subset. For
    ARID-5 on NTU-60: ``class_subset=(0, 26, 5, 7, 8)`` (drink water, jump
    up, pickup, sitting down, standing up).

    Args:
        class_subset (Sequence[int]): indices into the ``num_classes`` outputs
            of the trained head, distinct.
        num_classes (int): classes of the trained head (60 for NTU-60).
        **kwargs: the other :class:`GCNHead` arguments.
    """

    def __init__(self, class_subset: Sequence[int], num_classes: int, **kwargs) -> None:
        subset = [int(i) for i in class_subset]
        if not subset or len(set(subset)) != len(subset) or not all(
                0 <= i < num_classes for i in subset):
            raise ValueError(f'class_subset must be distinct indices in [0, {num_classes}), '
                             f'got {list(class_subset)}')
        super().__init__(num_classes=num_classes, **kwargs)
        # The fc keeps all rows (the checkpoint's shape); everything after it
        # (loss, label smoothing, top-k) sees the subset's classes.
        self.num_full_classes = num_classes
        self.num_classes = len(subset)
        self.register_buffer('class_subset', torch.tensor(subset, dtype=torch.long),
                             persistent=False)

    def forward(self, x: torch.Tensor, **kwargs) -> torch.Tensor:
        """Logits of the subset.

        Args:
            x (torch.Tensor): (N, M, C, T, V) backbone features.

        Returns:
            torch.Tensor: (N, len(class_subset)) logits.
        """
        return super().forward(x, **kwargs).index_select(1, self.class_subset)
