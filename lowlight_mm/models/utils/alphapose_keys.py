"""AlphaPose FastPose checkpoints -> this package's mmpose model, as pure functions.

AlphaPose's ``FastPose`` names its parts ``preact`` (the SE-ResNet),
``suffle1`` (a parameter-free PixelShuffle), ``duc1``/``duc2`` and
``conv_out``. They map one to one onto ``backbone`` (:class:`FastPoseResNet`),
``neck`` (:class:`DUCNeck`) and ``head.final_layer`` (:class:`SIKRHead`).
:func:`convert_fastpose_checkpoint` is the whole conversion of a file
(``tools/model_converters/alphapose_to_mmpose.py``).
"""
import os.path as osp
import re
from collections import OrderedDict
from typing import Dict, List, Mapping, Tuple

import torch
from torch import Tensor

from ...checkpoint import verify_checkpoint_file
from ...fileio import atomic_path
from ...utils.cli import InputError

__all__ = [
    'KEYPOINT_DATASETS', 'AlphaPoseConversionError', 'detect_fastpose_arch',
    'alphapose_to_mmpose_key', 'mmpose_to_alphapose_key', 'fastpose_modules',
    'expected_mmpose_shapes',
    'convert_fastpose_state_dict', 'load_alphapose_state_dict', 'convert_fastpose_checkpoint'
]

# Number of keypoints -> mmpose dataset config (under configs/_base_/datasets).
KEYPOINT_DATASETS = {17: 'coco', 26: 'halpe26', 136: 'halpe'}

_DEPTHS = {  # (bottleneck, blocks per stage) -> depth
    (False, (2, 2, 2, 2)): 18,
    (False, (3, 4, 6, 3)): 34,
    (True, (3, 4, 6, 3)): 50,
    (True, (3, 4, 23, 3)): 101,
    (True, (3, 8, 36, 3)): 152,
}
_BLOCK_RE = re.compile(r'^preact\.layer([1-4])\.(\d+)\.')


class AlphaPoseConversionError(InputError):
    """An AlphaPose checkpoint that cannot be converted; the message lists why.

    An :class:`~lowlight_mm.utils.cli.InputError` (so a ``ValueError``):
    tools report it as one line and exit code 2.
    """


def _strip_module(state_dict: Mapping[str, Tensor]) -> Dict[str, Tensor]:
    # DataParallel checkpoints prefix every key with 'module.'.
    return OrderedDict(
        (k[len('module.'):] if k.startswith('module.') else k, v)
        for k, v in state_dict.items())


def detect_fastpose_arch(state_dict: Mapping[str, Tensor]) -> dict:
    """Read depth, K and neck widths off an AlphaPose FastPose state dict.

    Args:
        state_dict (Mapping[str, Tensor]): AlphaPose keys, ``module.``
            prefix allowed.

    Returns:
        dict: ``depth``, ``num_keypoints``, ``conv_dim`` and
        ``duc_channels`` (tuple of the DUC conv widths).

    Raises:
        AlphaPoseConversionError: if the keys are not FastPose's.
    """
    sd = _strip_module(state_dict)
    needed = ['preact.conv1.weight', 'duc1.conv.weight', 'conv_out.weight']
    missing = [k for k in needed if k not in sd]
    if missing:
        sample = ', '.join(list(sd)[:3]) or '(no keys)'
        raise AlphaPoseConversionError(
            f'not an AlphaPose FastPose checkpoint: missing {missing}; its '
            f'first keys are {sample}')
    blocks = [set() for _ in range(4)]
    for k in sd:
        m = _BLOCK_RE.match(k)
        if m:
            blocks[int(m.group(1)) - 1].add(int(m.group(2)))
    counts = tuple(len(b) for b in blocks)
    bottleneck = 'preact.layer1.0.conv3.weight' in sd
    depth = _DEPTHS.get((bottleneck, counts))
    if depth is None:
        raise AlphaPoseConversionError(
            f'unknown SE-ResNet layout: blocks per stage {counts}, '
            f'{"bottleneck" if bottleneck else "basic"} blocks; expected '
            'ResNet-18/34/50/101/152')
    duc_channels = []
    while f'duc{len(duc_channels) + 1}.conv.weight' in sd:
        duc_channels.append(
            int(sd[f'duc{len(duc_channels) + 1}.conv.weight'].shape[0]))
    conv_out = sd['conv_out.weight']
    if conv_out.ndim != 4:
        raise AlphaPoseConversionError(
            f'conv_out.weight must be a 4-d conv weight, got shape '
            f'{tuple(conv_out.shape)}')
    return dict(
        depth=depth,
        num_keypoints=int(conv_out.shape[0]),
        conv_dim=int(conv_out.shape[1]),
        duc_channels=tuple(duc_channels))


def alphapose_to_mmpose_key(key: str) -> str:
    """Map one AlphaPose FastPose key to its mmpose model key.

    Args:
        key (str): e.g. ``'preact.layer1.0.se.fc.0.weight'``.

    Returns:
        str: e.g. ``'backbone.layer1.0.se.fc.0.weight'``; ``''`` when the key
        has no counterpart.
    """
    if key.startswith('preact.'):
        return 'backbone.' + key[len('preact.'):]
    if re.match(r'^duc\d+\.', key):
        return 'neck.' + key
    if key in ('conv_out.weight', 'conv_out.bias'):
        return 'head.final_layer.' + key.split('.')[-1]
    return ''


def mmpose_to_alphapose_key(key: str) -> str:
    """Inverse of :func:`alphapose_to_mmpose_key`, for error messages."""
    if key.startswith('backbone.'):
        return 'preact.' + key[len('backbone.'):]
    if key.startswith('neck.'):
        return key[len('neck.'):]
    if key.startswith('head.final_layer.'):
        return 'conv_out.' + key.split('.')[-1]
    return key


def fastpose_modules(arch: dict):
    """Backbone, neck and head configs of the mmpose FastPose for ``arch``."""
    backbone = dict(type='FastPoseResNet', depth=arch['depth'])
    in_channels = 2048 if arch['depth'] >= 50 else 512
    neck = dict(
        type='DUCNeck',
        in_channels=in_channels,
        duc_channels=tuple(arch['duc_channels']))
    head = dict(
        type='SIKRHead',
        in_channels=arch['conv_dim'],
        num_joints=arch['num_keypoints'])
    return backbone, neck, head


def expected_mmpose_shapes(arch: dict) -> Dict[str, Tuple[int, ...]]:
    """Key -> shape of the mmpose model's state dict for ``arch``.

    The modules are built on the meta device, so nothing is allocated.
    """
    from mmpose.registry import MODELS

    from .. import backbones, heads, necks  # noqa: F401  (registration)
    shapes = OrderedDict()
    with torch.device('meta'):
        for prefix, cfg in zip(('backbone', 'neck', 'head'),
                               fastpose_modules(arch)):
            try:
                module = MODELS.build(cfg)
            except (ValueError, RuntimeError) as e:
                raise AlphaPoseConversionError(
                    f'cannot build the mmpose {prefix} {cfg}: {e}') from e
            for k, v in module.state_dict().items():
                shapes[f'{prefix}.{k}'] = tuple(v.shape)
    return shapes


def convert_fastpose_state_dict(
        state_dict: Mapping[str, Tensor],
        num_keypoints: int = None) -> Tuple[Dict[str, Tensor], dict]:
    """Convert an AlphaPose FastPose state dict, validating every key.

    Args:
        state_dict (Mapping[str, Tensor]): AlphaPose keys (``module.``
            prefix allowed).
        num_keypoints (int, optional): the K the caller expects; a
            checkpoint with another K is rejected.

    Returns:
        tuple: the mmpose state dict (``backbone.*``, ``neck.*``,
        ``head.final_layer.*``) and the detected ``arch`` dict.

    Raises:
        AlphaPoseConversionError: listing every key that did not map, is
        missing or has the wrong shape, or a K that is not 17, 26 or 136.
    """
    sd = _strip_module(state_dict)
    if any(k.startswith(('backbone.', 'head.')) for k in sd):
        raise AlphaPoseConversionError(
            'this is already an mmpose-style checkpoint (keys start with '
            "'backbone.'/'head.'), not an AlphaPose one")
    arch = detect_fastpose_arch(sd)
    k = arch['num_keypoints']
    if k not in KEYPOINT_DATASETS:
        raise AlphaPoseConversionError(
            f'conv_out has {k} keypoints; expected one of '
            + ', '.join(f'{n} ({d})' for n, d in KEYPOINT_DATASETS.items()))
    if num_keypoints is not None and k != num_keypoints:
        raise AlphaPoseConversionError(
            f'conv_out has {k} keypoints but {num_keypoints} were expected')
    expected = expected_mmpose_shapes(arch)

    problems: List[str] = []
    out = OrderedDict()
    seen = set()  # mapped keys, also the misshapen ones (reported once)
    for key, value in sd.items():
        new = alphapose_to_mmpose_key(key)
        if not new or new not in expected:
            problems.append(f'unexpected key {key!r}')
            continue
        seen.add(new)
        if not isinstance(value, Tensor):
            problems.append(f'{key!r} is a {type(value).__name__}, not a '
                            'tensor')
            continue
        if tuple(value.shape) != expected[new]:
            problems.append(f'{key!r} has shape {tuple(value.shape)}, '
                            f'expected {expected[new]}')
            continue
        out[new] = value
    for new in expected:
        if new in seen:
            continue
        if new.endswith('num_batches_tracked'):
            # Older torch saved no counter; BN loads 0 for it anyway.
            out[new] = torch.tensor(0, dtype=torch.long)
        else:
            problems.append(f'missing key {mmpose_to_alphapose_key(new)!r}')
    if problems:
        raise AlphaPoseConversionError(
            f'{len(problems)} problem(s) converting a FastPose-R'
            f'{arch["depth"]} (K={k}) checkpoint:\n  ' + '\n  '.join(problems))
    return OrderedDict((key, out[key]) for key in expected), arch


def load_alphapose_state_dict(path: str) -> dict:
    """The state dict of an AlphaPose checkpoint file (bare, or under ``state_dict``).

    Raises:
        AlphaPoseConversionError: the file is not a torch checkpoint, or not a dict.
    """
    # AlphaPose saves a bare state dict of tensors: weights-only is enough.
    verify_checkpoint_file(path)  # a '-<sha8>.pth' name is checked before unpickling
    try:
        ckpt = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as e:  # a bad file fails with many exception types
        first = (str(e).strip().splitlines() or [''])[0]
        raise AlphaPoseConversionError(
            f'cannot read as a torch checkpoint: {type(e).__name__}: '
            f'{first}') from None
    if isinstance(ckpt, dict) and isinstance(ckpt.get('state_dict'), dict):
        ckpt = ckpt['state_dict']
    if not isinstance(ckpt, dict):
        raise AlphaPoseConversionError(
            f'expected a dict of tensors, got a {type(ckpt).__name__}')
    return ckpt


def _dataset_meta(num_keypoints: int) -> dict:
    from mmpose.datasets.datasets.utils import parse_pose_metainfo
    name = KEYPOINT_DATASETS[num_keypoints]
    return parse_pose_metainfo(
        dict(from_file=f'configs/_base_/datasets/{name}.py'))


def convert_fastpose_checkpoint(src: str, dst: str, num_keypoints: int = None) -> dict:
    """Convert the AlphaPose FastPose checkpoint ``src`` to an mmpose one at ``dst``.

    ``dst`` is mmengine-style (``state_dict`` + ``meta.dataset_meta`` +
    ``meta.converted_from``), written atomically, and only when every key
    and shape maps.

    Returns:
        dict: the detected architecture (:func:`detect_fastpose_arch`).

    Raises:
        AlphaPoseConversionError: naming ``src`` and every problem found.
    """
    try:
        state_dict = load_alphapose_state_dict(src)
        converted, arch = convert_fastpose_state_dict(state_dict,
                                                      num_keypoints)
    except AlphaPoseConversionError as e:
        raise AlphaPoseConversionError(f'{src}: {e}') from None
    ckpt = dict(
        state_dict=converted,
        meta=dict(
            dataset_meta=_dataset_meta(arch['num_keypoints']),
            converted_from=dict(
                source='AlphaPose FastPose', file=osp.basename(src),
                **{k: (list(v) if isinstance(v, tuple) else v)
                   for k, v in arch.items()})))
    with atomic_path(dst) as tmp:
        torch.save(ckpt, tmp)
    return arch
