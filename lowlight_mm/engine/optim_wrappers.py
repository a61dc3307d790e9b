"""bfloat16 autocast training on any device, the CPU included.

mmengine's ``AmpOptimWrapper`` asserts a GPU/NPU/MLU/MUSA device and always
builds a ``GradScaler``. Neither is needed for bfloat16: it has fp32's
exponent range, so gradients do not underflow and need no loss scaling, and
torch autocasts to it on the CPU, where oneDNN runs bf16 convolutions on
AMX / AVX512-BF16 units. On this project's 2-core Xeon (AMX) a toy training
step runs about 1.7x faster (docs/benchmarks.md). On a CPU without those
units oneDNN emulates bf16 and the same step is 17-21x slower (an AVX2
EPYC, docs/benchmarks.md), so by default the wrapper then trains in fp32 and
says so once.
"""
from contextlib import contextmanager
from fnmatch import fnmatch
from typing import Optional, Sequence

import torch
import torch.nn as nn
from mmengine.logging import print_log
from mmengine.optim import OptimWrapper
from mmengine.registry import OPTIM_WRAPPERS
from mmengine.runner.amp import autocast


def _to_fp32(module, args, output):
    if isinstance(output, torch.Tensor) and output.dtype == torch.bfloat16:
        return output.float()
    if isinstance(output, (tuple, list)):
        return type(output)(_to_fp32(module, args, o) for o in output)
    return output


UNSUPPORTED_POLICIES = ('fp32', 'error', 'emulate')


def cpu_has_bf16() -> bool:
    """Whether oneDNN runs bf16 natively on this CPU (AVX512-BF16 or AMX)."""
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


class BF16OptimWrapper(OptimWrapper):
    """An ``OptimWrapper`` that runs forward and loss under bf16 autocast.

    Parameters, gradients and optimizer state stay fp32; only the ops that
    torch's autocast lists (convolutions, matmuls) run in bfloat16. Use it in
    a config as ``optim_wrapper = dict(type='BF16OptimWrapper',
    optimizer=...)``; every other ``OptimWrapper`` argument is accepted.

    Args:
        device_type (str, optional): 'cpu', 'cuda', ...; by default the
            device of the model's first parameter.
        fp32_modules (Sequence[str]): names of submodules whose outputs are
            cast back to float32, for code that hands them to numpy (numpy
            has no bfloat16): mmpose's ``HeatmapHead.loss`` computes its
            accuracy with ``to_numpy`` on the output of ``head.final_layer``.
            A name must exist; a pattern with ``*?[`` (fnmatch, e.g.
            ``'*final_layer'``) may match any number of modules.
        unsupported (str): what to do on a CPU without native bf16:
            ``'fp32'`` (default) trains without autocast and logs a warning
            once, ``'error'`` raises, ``'emulate'`` autocasts anyway.
        **kwargs: ``OptimWrapper``'s arguments.
    """

    def __init__(self, device_type: Optional[str] = None,
                 fp32_modules: Optional[Sequence[str]] = (),
                 unsupported: str = 'fp32', **kwargs):
        if unsupported not in UNSUPPORTED_POLICIES:
            raise ValueError(f'BF16OptimWrapper: unsupported must be one of '
                             f'{UNSUPPORTED_POLICIES}, got {unsupported!r}')
        super().__init__(**kwargs)
        self.unsupported = unsupported
        self._warned = False
        self.device_type = device_type
        self.fp32_modules = tuple(fp32_modules or ())
        self._hooked = None

    def _hook_fp32_modules(self, model: nn.Module):
        if self._hooked is model or not self.fp32_modules:
            return
        modules = dict(model.named_modules())
        for name in self.fp32_modules:
            if any(c in name for c in '*?['):  # a pattern may match nothing
                hits = [m for k, m in modules.items()
                        if fnmatch(k, name) or fnmatch(k, f'module.{name}')]
            else:
                # A DDP wrapper prefixes every name with 'module.'.
                hit = modules.get(name, modules.get(f'module.{name}'))
                if hit is None:
                    raise KeyError(f'BF16OptimWrapper: the model has no submodule '
                                   f'{name!r} (fp32_modules)')
                hits = [hit]
            for module in hits:
                module.register_forward_hook(_to_fp32)
        self._hooked = model

    @contextmanager
    def optim_context(self, model: nn.Module):
        device_type = self.device_type
        if device_type is None:
            param = next(model.parameters(), None)
            device_type = 'cpu' if param is None else param.device.type
        if device_type == 'cuda' and not torch.cuda.is_bf16_supported():
            raise RuntimeError('BF16OptimWrapper: this CUDA device has no bfloat16 '
                               "support; use mmengine's AmpOptimWrapper (fp16) instead")
        if device_type == 'cpu' and self.unsupported != 'emulate' and not cpu_has_bf16():
            if self.unsupported == 'error':
                raise RuntimeError('BF16OptimWrapper: this CPU has no native bfloat16 '
                                   '(AVX512-BF16 or AMX); set unsupported="fp32" or "emulate"')
            if not self._warned:
                print_log('BF16OptimWrapper: this CPU has no native bfloat16 (AVX512-BF16 '
                          'or AMX), where emulated bf16 is many times slower; training in '
                          'fp32', logger='current', level=30)
                self._warned = True
            with super().optim_context(model):
                yield
            return
        self._hook_fp32_modules(model)
        with super().optim_context(model), autocast(device_type=device_type,
                                                    dtype=torch.bfloat16):
            yield


# Pose and action configs build optimizer wrappers from their own scope.
# mmengine's root registry, the parent of mmpose's and mmaction's: both find it
# there, and this module imports neither stack.
OPTIM_WRAPPERS.register_module(module=BF16OptimWrapper)
