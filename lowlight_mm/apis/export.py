"""Model export glue: a config and checkpoint to the ONNX graph (float or INT8) the lean path runs.

This sits above :mod:`.inference` (which builds the models, ``init_upstream``)
and :mod:`.lean` (which knows the networks and their inputs), so each of them
imports only downward. ``tools/deployment/export_onnx.py`` wraps
:func:`export_network`.
"""
import os.path as osp
import tempfile
from typing import Optional

import numpy as np

from ..utils.cli import InputError
from ..utils.pipelines import model_test_pipeline
from .backends import OnnxNet, TorchNet, export_onnx, quantize_onnx
from .inference import init_upstream
from .int8_graph import export_int8_ready
from .lean import (CALIB_IMAGES, DetectorNetwork, LeanDetector, LeanTopdownPose, PoseNetwork,
                   find_step, lean_pose_support)

__all__ = ['build_model', 'export_network']


def build_model(kind: str, config, checkpoint: Optional[str]):
    """The pose model (``kind='pose'``) or detector (``'det'``) in eval mode on the CPU."""
    if kind not in ('pose', 'det'):
        raise InputError(f"kind must be 'pose' or 'det', got {kind!r}")
    for path in [config if isinstance(config, str) else None, checkpoint]:
        if path and '::' not in path and not osp.isfile(path):
            raise InputError(f'{path}: no such file')
    if kind == 'pose':
        from mmpose.apis import init_model
        model = init_upstream(init_model, config, checkpoint, device='cpu').eval()
        why = lean_pose_support(model)
        if why is not None:
            raise InputError(f'{config}: the lean pose path cannot run it: {why}')
        return model
    from mmdet.apis import init_detector
    return init_upstream(init_detector, config, checkpoint, device='cpu').eval()


def export_network(kind: str, config, checkpoint: Optional[str], out: str,
                   check: bool = True, int8: bool = False,
                   calib_images: int = CALIB_IMAGES) -> float:
    """Export the network of a pose model or detector to ONNX, as the lean path runs it.

    Args:
        kind (str): ``'pose'`` (a top-down mmpose model) or ``'det'`` (an mmdet
            one-stage detector).
        config: Its config path (``pkg::`` names allowed) or Config.
        checkpoint (str, optional): Its weights.
        out (str): The ``.onnx`` file, written atomically.
        check (bool): Run ONNX Runtime and torch on the same input and compare.
        int8 (bool): Write the INT8 graph (ONNX Runtime static QDQ
            quantisation, :func:`~.backends.quantize_onnx`) calibrated on
            ``calib_images`` toy-world images, day and night
            (:mod:`.calibration`), for ``backend='onnxruntime-int8'``. A pose
            network is first rewritten, with the same float outputs, to fit
            ONNX Runtime's INT8 convolution kernel (:mod:`.int8_graph`).
        calib_images (int): Calibration images for ``int8``.

    Returns:
        float: max ``|onnxruntime - torch|`` over the outputs (nan when
        ``check`` is off): on a random input for the float graph, and on the
        calibration inputs for INT8, whose ranges are fitted to real images.
    """
    model = build_model(kind, config, checkpoint)
    rng = np.random.default_rng(0)
    if kind == 'pose':
        affine = find_step(model_test_pipeline(model.cfg), 'TopdownAffine')
        w, h = (int(v) for v in affine['input_size'])
        example = rng.standard_normal((2, 3, h, w)).astype(np.float32)
        module, names, dyn = PoseNetwork(model), ['logits'], False
        calibration = LeanTopdownPose(model).calibration_inputs if int8 else None
    else:
        lean = LeanDetector(model)  # checks the pipeline, and knows the input size
        example, _ = lean.prepare([np.zeros((480, 640, 3), np.uint8)])
        example = example + rng.standard_normal(example.shape).astype(np.float32)
        module, names, dyn = DetectorNetwork(model), \
            [f'out{i}' for i in range(sum(lean.groups))], True
        calibration = lean.calibration_inputs if int8 else None
    if not int8:
        export_onnx(module, example, out, names, dynamic_hw=dyn)
        inputs = [example]
    else:
        inputs = calibration(calib_images)
        with tempfile.TemporaryDirectory(prefix='lowlight_mm_onnx_') as d:
            if kind == 'pose':
                fp32 = export_int8_ready(module, example, osp.join(d, 'net.onnx'), names)
            else:  # the detector (depthwise, concatenations) is left as exported
                fp32 = export_onnx(module, example, osp.join(d, 'net.onnx'), names,
                                   dynamic_hw=dyn)
            quantize_onnx(fp32, out, inputs)
    if not check:
        return float('nan')
    ref_net, got_net = TorchNet(module), OnnxNet(out)
    return max(float(np.abs(a - b).max()) for x in inputs
               for a, b in zip(got_net(x), ref_net(x)))

