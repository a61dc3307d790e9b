"""SIKRHead: AlphaPose's Symmetric Integral Keypoint Regression head."""
from typing import Optional, Sequence, Tuple, Union

import numpy as np
import torch
from mmengine.structures import PixelData
from torch import Tensor, nn

from mmpose.evaluation.functional import keypoint_pck_accuracy
from mmpose.models.heads.base_head import BaseHead
from mmpose.models.utils.tta import flip_coordinates, flip_heatmaps
from mmpose.registry import KEYPOINT_CODECS, MODELS
from mmpose.utils.tensor_utils import to_numpy
from mmpose.utils.typing import (ConfigType, OptConfigType, OptSampleList,
                                 Predictions)

from ..ops.integral import sikr_coords

__all__ = ['SIKRHead']


@MODELS.register_module()
class SIKRHead(BaseHead):
    """Symmetric Integral Keypoint Regression head (AlphaPose FastPose).

    A 3x3 conv turns the neck's features into K logits. Training supervises
    the sigmoid-normalised integral coordinates with :class:`SIKRLoss` through
    the symmetric backward of :func:`sikr_coords`; prediction decodes the
    coordinates to input space and reports the max-pixel sigmoid confidence
    as ``keypoint_scores`` (unlike mmpose's integral heads, whose scores are
    constant 1).

    Unlike :class:`mmpose.models.IntegralRegressionHead` this head registers
    no ``_load_state_dict_pre_hook``: its state dict loads verbatim.

    Args:
        in_channels (int): channels of the last neck feature map.
        num_joints (int): number of keypoints K.
        amplitude (float, optional): symmetric-gradient amplitude A
            (AlphaPose: 2). ``None`` trains with the plain integral gradient.
        loss (dict): loss config. Defaults to ``dict(type='SIKRLoss')``.
        decoder (dict, optional): a regression codec (``RegressionLabel`` or
            ``IntegralRegressionLabel``) that maps normalised coordinates to
            input space.
        init_cfg (dict, optional): defaults to AlphaPose's normal(0, 0.001)
            weights and zero bias on the final conv.
    """

    def __init__(self,
                 in_channels: Union[int, Sequence[int]],
                 num_joints: int,
                 amplitude: Optional[float] = 2.0,
                 loss: ConfigType = dict(type='SIKRLoss'),
                 decoder: OptConfigType = None,
                 init_cfg: OptConfigType = None):
        if init_cfg is None:
            init_cfg = self.default_init_cfg
        super().__init__(init_cfg)
        if not isinstance(in_channels, int):
            raise ValueError(
                f'{self.__class__.__name__} takes one feature map: '
                f'in_channels must be an int, got {in_channels!r}')
        self.in_channels = in_channels
        self.num_joints = num_joints
        self.amplitude = amplitude
        self.loss_module = MODELS.build(loss)
        self.decoder = (
            KEYPOINT_CODECS.build(decoder) if decoder is not None else None)
        self.final_layer = nn.Conv2d(
            in_channels, num_joints, kernel_size=3, stride=1, padding=1)

    @property
    def default_init_cfg(self):
        return [dict(type='Normal', layer=['Conv2d'], std=0.001, bias=0)]

    def forward(self, feats: Tuple[Tensor]) -> Tensor:
        """Args:
            feats (tuple[Tensor]): neck features; the last, shape
                (B, C, H, W), is used.

        Returns:
            Tensor: raw logits, shape (B, K, H, W).
        """
        return self.final_layer(feats[-1])

    def _coords_scores(self, feats: Tuple[Tensor]):
        logits = self.forward(feats)
        coords, scores = sikr_coords(logits, self.amplitude)
        return logits, coords, scores

    def predict(self,
                feats: Union[Tuple[Tensor], list],
                batch_data_samples: OptSampleList,
                test_cfg: ConfigType = {}) -> Predictions:
        """Decode keypoints and confidences.

        Args:
            feats (tuple[Tensor] | list[tuple[Tensor]]): features, or
                ``[orig, flipped]`` under ``test_cfg['flip_test']``.
            batch_data_samples (list[PoseDataSample]): their metainfo gives
                ``flip_indices`` and ``input_size`` for the flip test.
            test_cfg (dict): ``flip_test``, ``shift_coords`` (default True)
                and ``output_heatmaps``.

        Returns:
            list[InstanceData] | tuple: per sample ``keypoints`` (1, K, 2) in
            input space and ``keypoint_scores`` (1, K); with
            ``output_heatmaps`` also a list of ``PixelData(heatmaps=(K, H,
            W))`` holding the sigmoid confidence maps.
        """
        if test_cfg.get('flip_test', False):
            assert isinstance(feats, list) and len(feats) == 2
            meta = batch_data_samples[0].metainfo
            flip_indices = meta['flip_indices']
            logits, coords, scores = self._coords_scores(feats[0])
            logits_f, coords_f, scores_f = self._coords_scores(feats[1])
            coords_f = flip_coordinates(
                coords_f.clone(),
                flip_indices=flip_indices,
                shift_coords=test_cfg.get('shift_coords', True),
                input_size=meta['input_size'])
            scores_f = scores_f[:, flip_indices]
            coords = (coords + coords_f) * 0.5
            scores = (scores + scores_f) * 0.5
            heatmaps = (logits.float().sigmoid() + flip_heatmaps(
                logits_f.float().sigmoid(),
                flip_mode='heatmap',
                flip_indices=flip_indices,
                shift_heatmap=False)) * 0.5
        else:
            logits, coords, scores = self._coords_scores(feats)
            heatmaps = None

        preds = self.decode(coords.detach().unsqueeze(1))  # (B, 1, K, 2)
        scores_np = to_numpy(scores.detach())
        for pred, score in zip(preds, scores_np):
            pred.keypoint_scores = score[None].astype(np.float32)

        if test_cfg.get('output_heatmaps', False):
            if heatmaps is None:
                heatmaps = logits.float().sigmoid()
            return preds, [PixelData(heatmaps=hm) for hm in heatmaps.detach()]
        return preds

    def loss(self,
             feats: Tuple[Tensor],
             batch_data_samples: OptSampleList,
             train_cfg: ConfigType = {}) -> dict:
        """SIKR loss and PCK@0.05 accuracy of a batch.

        Args:
            feats (tuple[Tensor]): neck features.
            batch_data_samples (list[PoseDataSample]): with
                ``gt_instance_labels.keypoint_labels`` (1, K, 2) in [0, 1] and
                ``keypoint_weights`` (1, K) from a regression codec.

        Returns:
            dict: ``loss_kpt`` and ``acc_pose``.
        """
        _, pred_coords, _ = self._coords_scores(feats)
        labels = torch.cat([
            d.gt_instance_labels.keypoint_labels for d in batch_data_samples
        ]).to(pred_coords)
        weights = torch.cat([
            d.gt_instance_labels.keypoint_weights for d in batch_data_samples
        ]).to(pred_coords)
        losses = dict(loss_kpt=self.loss_module(pred_coords, labels, weights))
        _, avg_acc, _ = keypoint_pck_accuracy(
            pred=to_numpy(pred_coords.detach()),
            gt=to_numpy(labels),
            mask=to_numpy(weights) > 0,
            thr=0.05,
            norm_factor=np.ones((pred_coords.size(0), 2), dtype=np.float32))
        losses['acc_pose'] = torch.tensor(avg_acc, device=labels.device)
        return losses
