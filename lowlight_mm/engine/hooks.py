"""Channels-last (NHWC) memory format for a whole train / val / test run.

oneDNN's CPU convolutions run faster on NHWC tensors than on PyTorch's default
NCHW: one training step of the demo's width-12 FastPose + SIKR at 128x96,
batch 32, one thread, took 394 ms against 469 ms (benchmarks/bench_channels_last.py,
docs/benchmarks.md). Most of it needs the input in channels-last as well as
the weights: converted weights with an NCHW input gained about half as much. The hook does both. It changes the
float summation order of the convolutions, not what is computed: results
agree to rounding, not bit for bit.
"""
import torch
from mmengine.hooks import Hook
from mmengine.model import is_model_wrapper
from mmengine.registry import HOOKS


def _inputs_to_channels_last(module, args, output):
    inputs = output.get('inputs') if isinstance(output, dict) else None
    if isinstance(inputs, torch.Tensor) and inputs.dim() == 4:
        output['inputs'] = inputs.contiguous(memory_format=torch.channels_last)
    return output


class ChannelsLastHook(Hook):
    """Put the model's 4-D parameters and buffers, and the batches its data
    preprocessor makes, into ``torch.channels_last``.

    Add it to a config as ``custom_hooks = [dict(type='ChannelsLastHook')]``.
    It acts in ``before_run``, which ``Runner.train``, ``val`` and ``test``
    call before they initialise or load weights: initialisers and
    ``load_state_dict`` write into the converted tensors in place, keeping
    their layout, and checkpoints load into either layout. The optimizer
    holds the same parameter objects, converted in place.
    """

    priority = 'VERY_HIGH'

    def __init__(self):
        self._hooked = None

    def before_run(self, runner) -> None:
        model = runner.model.module if is_model_wrapper(runner.model) else runner.model
        if self._hooked is model:
            return
        preprocessor = getattr(model, 'data_preprocessor', None)
        if not isinstance(preprocessor, torch.nn.Module):
            raise TypeError('ChannelsLastHook: the model has no data_preprocessor module '
                            'to put the batches into channels-last')
        model.to(memory_format=torch.channels_last)
        preprocessor.register_forward_hook(_inputs_to_channels_last)
        self._hooked = model


# Registered in mmengine's root HOOKS, the parent of mmpose's and mmaction's,
# so that both stacks' runners find it and this module imports neither.
HOOKS.register_module(module=ChannelsLastHook)
