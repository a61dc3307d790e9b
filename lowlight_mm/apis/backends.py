"""Inference back-ends: a network as ``numpy in -> numpy out``, run by torch or ONNX Runtime.

The lean detector and pose paths (:mod:`.lean`) do their pre- and
post-processing in numpy and hand only the network to a back-end, so the
two back-ends run the same arithmetic around the same graph:

* :class:`TorchNet`: an ``nn.Module`` under ``torch.no_grad()``.
* :class:`OnnxNet`: an ONNX file (``tools/deployment/export_onnx.py``) in an
  ``onnxruntime.InferenceSession`` on the CPU.
* ``'onnxruntime-int8'``: the same with an INT8 graph, ONNX Runtime's static
  QDQ quantisation (:func:`quantize_onnx`) calibrated on toy-world inputs.

onnxruntime is optional (``requirements/optional.txt``); without it,
``backend='onnxruntime'`` fails with one line naming the package.
"""
import os.path as osp
from typing import List, Optional, Sequence

import numpy as np

from ..fileio import owned_temp
from ..utils.cli import InputError

__all__ = ['BACKENDS', 'ONNX_BACKENDS', 'TorchNet', 'OnnxNet', 'export_onnx', 'quantize_onnx',
           'is_int8_graph', 'check_backend']

BACKENDS = ('torch', 'onnxruntime', 'onnxruntime-int8')
# OnnxNet's ``spin`` when none is given (benchmarks/bench_stream.py --ort-spin off sets it
# False to measure the pools sleeping between operators as they did before)
DEFAULT_SPIN = True
ONNX_BACKENDS = ('onnxruntime', 'onnxruntime-int8')  # the ones that run an ONNX graph


def check_backend(backend: str) -> str:
    """``backend`` if it is one of :data:`BACKENDS`, else a ``ValueError`` naming them."""
    if backend not in BACKENDS:
        raise ValueError(f'backend must be one of {BACKENDS}, got {backend!r}')
    return backend


class TorchNet:
    """A module whose forward takes one ``(N, 3, H, W)`` tensor and returns tensors.

    Args:
        module (nn.Module): In eval mode; its outputs are a tensor or a
            (nested) tuple/list of tensors, flattened in order.
        device (str): Where the input goes.
    """

    def __init__(self, module, device: str = 'cpu'):
        self.module = module.eval()
        self.device = device

    def __call__(self, x: np.ndarray) -> List[np.ndarray]:
        """Args:
            x (np.ndarray): ``(N, 3, H, W)`` float32.

        Returns:
            list[np.ndarray]: The outputs, flattened.
        """
        import torch
        with torch.no_grad():
            out = self.module(torch.from_numpy(np.ascontiguousarray(x)).to(self.device))
        return [t.detach().float().cpu().numpy() for t in _flatten(out)]


def _flatten(out):
    if isinstance(out, (list, tuple)):
        return [t for o in out for t in _flatten(o)]
    return [out]


class OnnxNet:
    """An ONNX graph run by ONNX Runtime on the CPU.

    Args:
        path (str): The ``.onnx`` file; its one input takes ``(N, 3, H, W)`` float32.
        threads (int, optional): Intra-op threads (default: ONNX Runtime's own).
        spin (bool): Let the pool threads spin-wait between the operators of a
            run (ONNX Runtime's default) instead of sleeping and waking per
            operator; they stop when the run returns either way
            (``session.force_spinning_stop``), since other work shares the
            cores between runs. Default :data:`DEFAULT_SPIN` (True).
    """

    def __init__(self, path: str, threads: Optional[int] = None, spin: Optional[bool] = None):
        try:
            import onnxruntime as ort
        except ImportError:
            raise InputError("backend 'onnxruntime' needs the onnxruntime package "
                             "(pip install onnxruntime; requirements/optional.txt)") from None
        if not osp.isfile(path):
            raise InputError(f'{path}: no such ONNX file (tools/deployment/export_onnx.py '
                             'writes it)')
        spin = DEFAULT_SPIN if spin is None else bool(spin)
        opts = ort.SessionOptions()
        if threads:
            opts.intra_op_num_threads = int(threads)
            opts.inter_op_num_threads = 1
        # ONNX Runtime's pool spin-waits between operators and, by default, for a while
        # after each run too; online, numpy, torch ops and other sessions run next on
        # the same few cores, so the pool stops spinning as soon as a run returns.
        # Within a run spinning saves a sleep and wake-up per operator: on 2 cores the
        # zoo's pose network for two people 3.3 -> 2.6 ms, RTMDet-tiny at 320
        # 29 -> 27 ms (docs/benchmarks.md, bench_stream).
        opts.add_session_config_entry('session.intra_op.allow_spinning', '1' if spin else '0')
        opts.add_session_config_entry('session.force_spinning_stop', '1')
        try:
            self.session = ort.InferenceSession(path, opts, providers=['CPUExecutionProvider'])
        except Exception as e:  # onnxruntime raises its own Fail/InvalidGraph types
            raise InputError(f'{path}: ONNX Runtime cannot load it: {e}') from None
        self.input_name = self.session.get_inputs()[0].name
        self.path = path

    def __call__(self, x: np.ndarray) -> List[np.ndarray]:
        return self.session.run(None, {self.input_name: np.ascontiguousarray(x, np.float32)})


def export_onnx(module, example: np.ndarray, path: str, output_names: Sequence[str],
                dynamic_hw: bool = False, opset: int = 17) -> str:
    """Write ``module`` as ONNX with a dynamic batch axis (and H, W when asked).

    torch's TorchScript-based exporter (``dynamo=False``) is used: the dynamo
    exporter needs onnxscript, and the graphs here (convolutions, pixel
    shuffle, pooling) are what the TorchScript exporter has long covered.

    Args:
        module (nn.Module): In eval mode.
        example (np.ndarray): ``(N, 3, H, W)`` float32 example input.
        path (str): Output file; written to a temporary name and renamed.
        output_names (list[str]): One name per flattened output.
        dynamic_hw (bool): Also make H and W dynamic (detectors take padded
            inputs of any size).
        opset (int): ONNX opset.

    Returns:
        str: ``path``.
    """
    import os
    import warnings

    import torch
    axes = {0: 'batch', 2: 'height', 3: 'width'} if dynamic_hw else {0: 'batch'}
    dynamic = {'input': axes}
    dynamic.update({n: {0: 'batch'} for n in output_names})
    # named for this process: a rerun after kill -9 sweeps it
    tmp = owned_temp(osp.dirname(osp.abspath(path)), suffix='.onnx')
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')  # the exporter's deprecation notes
            torch.onnx.export(module.eval(), (torch.from_numpy(example),), tmp, dynamo=False,
                              input_names=['input'], output_names=list(output_names),
                              dynamic_axes=dynamic, opset_version=opset)
        os.replace(tmp, path)
    finally:
        if osp.exists(tmp):
            os.remove(tmp)
    return path


_QUANT_OPS = {'QuantizeLinear', 'DequantizeLinear', 'QLinearConv', 'QLinearMatMul',
              'ConvInteger', 'MatMulInteger'}


def is_int8_graph(path: str) -> bool:
    """Whether the ONNX file at ``path`` holds quantised operators (QDQ or QOperator)."""
    import onnx
    graph = onnx.load(path, load_external_data=False).graph
    return any(n.op_type in _QUANT_OPS for n in graph.node)


def quantize_onnx(src: str, dst: str, inputs: Sequence[np.ndarray],
                  per_channel: bool = True, reduce_range: bool = True) -> str:
    """ONNX Runtime's static INT8 quantisation (QDQ) of a graph, calibrated on ``inputs``.

    Weights are signed INT8 (per output channel), activations unsigned INT8
    with MinMax ranges from the calibration inputs. ``reduce_range`` keeps
    weights to 7 bits: on CPUs without VNNI (AVX2 only) ONNX Runtime's
    u8 x s8 kernels add pairs of products in 16 bits, which full-range
    weights can saturate (onnxruntime's quantization docs).

    Args:
        src (str): The float32 ``.onnx`` file (one input).
        dst (str): The INT8 file; written to a temporary name and renamed.
        inputs (list[np.ndarray]): Calibration batches ``(N, 3, H, W)`` float32,
            as the network sees them (normalised).
        per_channel (bool): One scale per output channel of each weight.
        reduce_range (bool): 7-bit weights (see above).

    Returns:
        str: ``dst``.
    """
    import os
    try:
        from onnxruntime.quantization import (CalibrationDataReader, CalibrationMethod,
                                              QuantFormat, QuantType, quantize_static)
    except ImportError:
        raise InputError("INT8 needs onnxruntime's quantization module and onnx "
                         "(requirements/optional.txt)") from None
    if not len(inputs):
        raise ValueError('quantize_onnx needs at least one calibration batch')
    import onnxruntime as ort
    name = ort.InferenceSession(src, providers=['CPUExecutionProvider']).get_inputs()[0].name

    class _Reader(CalibrationDataReader):
        def __init__(self):
            self.it = iter(inputs)

        def get_next(self):
            x = next(self.it, None)
            return None if x is None else {name: np.ascontiguousarray(x, np.float32)}

    # named for this process, so a rerun after kill -9 sweeps it (fileio.owned_temp)
    tmp = owned_temp(osp.dirname(osp.abspath(dst)), suffix='.onnx')
    try:
        quantize_static(src, tmp, _Reader(), quant_format=QuantFormat.QDQ,
                        per_channel=per_channel, reduce_range=reduce_range,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        calibrate_method=CalibrationMethod.MinMax,
                        calibration_providers=['CPUExecutionProvider'])
        os.replace(tmp, dst)
    finally:
        if osp.exists(tmp):
            os.remove(tmp)
    return dst
