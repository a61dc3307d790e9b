"""Random-weight models saved as local checkpoints, for the video-tool tests.

Nothing is downloaded: the pose model is the project's toy SIKR FastPose
config, and the detector is mmdet's own RTMDet-tiny architecture, both at
random initialisation.
"""
import os.path as osp

from helpers import ROOT

TOY_POSE_CONFIG = osp.join(ROOT, 'configs', 'pose', 'sikr_fastpose-r18_toy-128x96.py')
RTMDET_TINY = 'mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py'


def save_random_pose_checkpoint(path, config=TOY_POSE_CONFIG, seed=0):
    """Build ``config`` at random weights (seeded) and save it as an mmengine checkpoint."""
    import torch
    import lowlight_mm  # noqa: F401
    from mmpose.apis import init_model
    torch.manual_seed(seed)
    model = init_model(config, None, device='cpu')
    torch.save({'state_dict': model.state_dict(),
                'meta': {'dataset_meta': model.dataset_meta}}, str(path))
    return str(path)


def rtmdet_tiny_config():
    """mmdet's RTMDet-tiny config, with its ImageNet-pretrained backbone init removed."""
    from mmengine.config import Config
    from lowlight_mm.apis.inference import resolve_config
    cfg = Config.fromfile(resolve_config(RTMDET_TINY))
    cfg.model.backbone.init_cfg = None
    return cfg


def save_random_rtmdet_checkpoint(path, seed=0, person_logit=3.0, box_side=2.0):
    """RTMDet-tiny at random weights, saved locally.

    At mmdet's own initialisation every box has zero size and every score is
    0.01, which would exercise nothing downstream. So two biases are set, and
    only those: the person logit (``person_logit``; other classes stay at
    mmdet's prior) and the box distances (``box_side`` strides on each side),
    leaving the random convolutions to scatter boxes and scores around them.
    """
    import torch
    import lowlight_mm  # noqa: F401
    from mmdet.registry import MODELS
    from mmengine.registry import DefaultScope
    cfg = rtmdet_tiny_config()
    torch.manual_seed(seed)
    with DefaultScope.overwrite_default_scope('mmdet'):
        model = MODELS.build(cfg.model)
    model.init_weights()
    with torch.no_grad():
        for conv in model.bbox_head.rtm_cls:
            conv.bias[0] = person_logit
        for conv in model.bbox_head.rtm_reg:
            conv.bias.fill_(box_side)
    torch.save({'state_dict': model.state_dict(), 'meta': {}}, str(path))
    return str(path)


TOY_ACTION_CONFIG = osp.join(ROOT, 'configs', 'action', 'stgcn_toy5-keypoint-2d.py')


def save_random_action_checkpoint(path, config=TOY_ACTION_CONFIG, seed=0, head_gain=1000.0):
    """The toy ST-GCN (5 classes) at random weights (seeded), saved locally.

    mmaction's head init (std 0.01) gives near-uniform scores whatever the
    input; ``head_gain`` scales the classifier so that different skeletons get
    measurably different scores, which the equality tests need to be able to fail.
    """
    import torch
    import lowlight_mm  # noqa: F401
    from mmaction.apis import init_recognizer
    torch.manual_seed(seed)
    model = init_recognizer(config, None, device='cpu')
    with torch.no_grad():
        model.cls_head.fc.weight.mul_(head_gain)
    torch.save({'state_dict': model.state_dict(), 'meta': {}}, str(path))
    return str(path)
