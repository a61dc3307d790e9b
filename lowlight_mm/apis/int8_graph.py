"""The float graph rewritten, with the same outputs, so ONNX Runtime's INT8 kernels fit it.

ONNX Runtime runs a static QDQ graph on x86 with ``QLinearConv``. Its fast
kernel there, MLAS's symmetric (indirect) convolution, takes a convolution
only when the input channels are a multiple of 4 and the output channels a
multiple of 8 and at least 16 (``MlasConvSymPackWSize``); any other falls
back to im2col and a general INT8 GEMM. FastPose-R18 at width 12 misses on
its stem (3 -> 12 channels, 7x7, stride 2), its first stage (12 -> 12) and
its head (24 -> 17): in the zoo's models those took about a third of the
INT8 time. Three rewrites, each exact in float:

* :func:`conv_se`: squeeze-excitation (``SELayer``: mean, two ``Linear``,
  sigmoid) as global average pooling and two 1x1 convolutions, so the
  block stays in 4-D and quantised end to end (no ``ReduceMean``, ``Gemm``
  and ``Unsqueeze`` in float between quantise/dequantise pairs, and fewer
  layout transposes). Applied to the torch module before export.
* :func:`kernel_aligned` on the exported ONNX graph:

  * the first convolution (stride 2, on the graph input) as
    ``SpaceToDepth(2)`` and a stride-1 convolution of half the kernel on 4x
    the channels (the input of 3 channels becomes 12);
  * convolution outputs zero-padded to the kernel's channel multiple (12 ->
    16, 17 -> 24), the padded channels carried through the element-wise ops
    and pooling that follow, read by zero weights, and sliced off at a graph
    output.

Zero channels stay zero through ReLU, max pooling and additions, so the
outputs are unchanged (:func:`kernel_aligned` checks it on a random input and
refuses otherwise). The float graph that ``backend='onnxruntime'`` runs is
not rewritten: in float the rewrites are not faster (NCHWc kernels have no
such alignment), so the float peer stays the exported graph.
"""
import copy
from typing import Dict, Tuple

import numpy as np

from .backends import export_onnx

__all__ = ['conv_se', 'kernel_aligned', 'aligned_channels', 'export_int8_ready']

# MLAS's symmetric INT8 convolution on AVX2/AVX-512 (convsym.cpp's dispatch tables)
IN_MULTIPLE, OUT_MULTIPLE, OUT_MIN = 4, 8, 16
# ops through which a zero-padded channel stays zero and in place
_CHANNELWISE = ('Relu', 'MaxPool', 'Add')


def aligned_channels(c: int) -> int:
    """The output channels MLAS's symmetric INT8 kernel takes: ``c`` rounded up."""
    return max(OUT_MIN, -(-c // OUT_MULTIPLE) * OUT_MULTIPLE)


def conv_se(module):
    """A copy of ``module`` whose ``SELayer`` blocks are pooling and 1x1 convolutions."""
    import torch
    from torch import nn

    from ..models.backbones import SELayer

    class _SEConv(nn.Module):
        def __init__(self, se):
            super().__init__()
            fc1, fc2 = se.fc[0], se.fc[2]
            self.pool = nn.AdaptiveAvgPool2d(1)
            self.fc1 = nn.Conv2d(fc1.in_features, fc1.out_features, 1)
            self.fc2 = nn.Conv2d(fc2.in_features, fc2.out_features, 1)
            with torch.no_grad():
                for conv, lin in ((self.fc1, fc1), (self.fc2, fc2)):
                    conv.weight.copy_(lin.weight[:, :, None, None])
                    conv.bias.copy_(lin.bias)

        def forward(self, x):
            return x * torch.sigmoid(self.fc2(torch.relu(self.fc1(self.pool(x)))))

    def swap(m):
        for name, child in m.named_children():
            if isinstance(child, SELayer):
                setattr(m, name, _SEConv(child))
            else:
                swap(child)

    out = copy.deepcopy(module)
    swap(out)
    return out.eval()


def export_int8_ready(module, example: np.ndarray, path: str, output_names) -> str:
    """Export a pose network (``PoseNetwork``) as the float graph to quantise: ``module``
    with :func:`conv_se`, exported (:func:`~.backends.export_onnx`), then
    :func:`kernel_aligned`; written to ``path``, which is returned."""
    import os

    tmp = export_onnx(conv_se(module), example, path + '.se.onnx', output_names)
    try:
        kernel_aligned(tmp, path)
    finally:
        os.remove(tmp)
    return path


def _attrs(node) -> dict:
    from onnx import helper
    return {a.name: helper.get_attribute_value(a) for a in node.attribute}


def _space_to_depth_stem(graph, init) -> bool:
    """The first convolution (stride 2, group 1, on the input) on ``SpaceToDepth(2)``."""
    from onnx import helper, numpy_helper
    inp = graph.input[0]
    dims = [d.dim_value for d in inp.type.tensor_type.shape.dim]
    users = [n for n in graph.node if inp.name in n.input]
    if len(dims) != 4 or not all(dims[2:]) or len(users) != 1 or users[0].op_type != 'Conv':
        return False
    conv, (h, w) = users[0], dims[2:]
    at = _attrs(conv)
    pads = list(at.get('pads', [0, 0, 0, 0]))
    if (list(at.get('strides', [1, 1])) != [2, 2] or at.get('group', 1) != 1
            or list(at.get('dilations', [1, 1])) != [1, 1] or h % 2 or w % 2
            or 'auto_pad' in at and at['auto_pad'] not in (b'NOTSET', 'NOTSET')):
        return False
    wt = numpy_helper.to_array(init[conv.input[1]])
    co, c, kh, kw = wt.shape
    # taps shifted by one where the padding is odd, so it becomes whole 2x2 cells
    sh = (pads[0] % 2, pads[1] % 2)
    eh, ew = kh + sh[0] + (kh + sh[0]) % 2, kw + sh[1] + (kw + sh[1]) % 2
    w8 = np.zeros((co, c, eh, ew), np.float32)
    w8[:, :, sh[0]:sh[0] + kh, sh[1]:sh[1] + kw] = wt
    # SpaceToDepth's channel (dy * 2 + dx) * C + c holds pixel (2y + dy, 2x + dx) of c
    w2 = w8.reshape(co, c, eh // 2, 2, ew // 2, 2).transpose(0, 3, 5, 1, 2, 4)
    w2 = np.ascontiguousarray(w2.reshape(co, 4 * c, eh // 2, ew // 2))
    ho = (h + pads[0] + pads[2] - kh) // 2 + 1
    wo = (w + pads[1] + pads[3] - kw) // 2 + 1
    top, left = pads[0] + sh[0], pads[1] + sh[1]
    bottom, right = 2 * (ho - 1) + eh - h - top, 2 * (wo - 1) + ew - w - left
    if min(bottom, right) < 0 or bottom % 2 or right % 2:
        return False
    init[conv.input[1]].CopyFrom(numpy_helper.from_array(w2, conv.input[1]))
    s2d = f'{inp.name}_space_to_depth'
    conv.input[0] = s2d
    del conv.attribute[:]
    conv.attribute.extend([
        helper.make_attribute('kernel_shape', [eh // 2, ew // 2]),
        helper.make_attribute('strides', [1, 1]), helper.make_attribute('group', 1),
        helper.make_attribute('pads', [top // 2, left // 2, bottom // 2, right // 2])])
    graph.node.insert(0, helper.make_node('SpaceToDepth', [inp.name], [s2d],
                                          name='stem_space_to_depth', blocksize=2))
    return True


def _pad_channels(graph, init) -> Dict[str, Tuple[int, int]]:
    """Zero-pad convolution outputs to :func:`aligned_channels`; ``{tensor: (real, padded)}``."""
    from onnx import helper, numpy_helper
    convs = [n for n in graph.node if n.op_type == 'Conv' and n.input[1] in init]
    users: Dict[str, list] = {}
    for n in graph.node:
        for i in n.input:
            users.setdefault(i, []).append(n)
    outputs = {o.name for o in graph.output}
    width: Dict[str, Tuple[int, int]] = {}
    for n in convs:
        co = init[n.input[1]].dims[0]
        if _attrs(n).get('group', 1) == 1 and aligned_channels(co) != co:
            width[n.output[0]] = (co, aligned_channels(co))
    # the padded channels flow through channel-wise ops; anything else reading them
    # (a depthwise conv, a concat, a reshape) would see them: then that tensor's
    # whole group is left as it was
    grow = True
    while grow:
        grow = False
        for n in graph.node:
            ins = [i for i in n.input if i in width]
            if n.op_type in _CHANNELWISE and ins and n.output[0] not in width:
                if n.op_type == 'Add' and len(ins) != len(n.input):
                    continue
                width[n.output[0]] = width[ins[0]]
                grow = True
    bad = set()
    for t in width:
        for u in users.get(t, []):
            ok = (u.op_type in _CHANNELWISE and all(i in width for i in u.input)
                  and width[u.output[0]] == width[t]) or \
                 (u.op_type == 'Conv' and u.input[0] == t and u.input[1] in init
                  and _attrs(u).get('group', 1) == 1)
            if not ok:
                bad.add(t)
    # a bad tensor spoils every tensor joined to it through channel-wise ops
    while bad:
        t = bad.pop()
        if t not in width:
            continue
        del width[t]
        for n in graph.node:
            if n.op_type in _CHANNELWISE and (t in n.input or t in n.output):
                bad.update(x for x in list(n.input) + list(n.output) if x in width)
    for n in convs:
        wt = numpy_helper.to_array(init[n.input[1]])
        co, ci = wt.shape[:2]
        co2 = width.get(n.output[0], (co, co))[1]
        ci2 = width.get(n.input[0], (ci, ci))[1]
        if (co2, ci2) == (co, ci):
            continue
        w2 = np.zeros((co2, ci2) + wt.shape[2:], wt.dtype)
        w2[:co, :ci] = wt
        init[n.input[1]].CopyFrom(numpy_helper.from_array(w2, n.input[1]))
        if len(n.input) > 2 and n.input[2]:
            b = numpy_helper.to_array(init[n.input[2]])
            init[n.input[2]].CopyFrom(numpy_helper.from_array(
                np.concatenate([b, np.zeros(co2 - co, b.dtype)]), n.input[2]))
    for name in sorted(outputs & set(width)):
        real = width[name][0]
        padded = f'{name}_channel_padded'
        for n in graph.node:
            for k, o in enumerate(n.output):
                if o == name:
                    n.output[k] = padded
            for k, i in enumerate(n.input):
                if i == name:
                    n.input[k] = padded
        consts = []
        for tag, v in (('starts', 0), ('ends', real), ('axes', 1)):
            consts.append(f'{name}_slice_{tag}')
            graph.initializer.append(numpy_helper.from_array(np.array([v], np.int64),
                                                             consts[-1]))
        graph.node.append(helper.make_node('Slice', [padded] + consts, [name],
                                           name=f'{name}_channel_slice'))
    return width


def kernel_aligned(src: str, dst: str, atol: float = 1e-3) -> dict:
    """Rewrite the float ONNX graph at ``src`` for MLAS's INT8 kernel (module note); write ``dst``.

    Args:
        src (str): A float32 ``.onnx`` file with one 4-D input, its H and W fixed.
        dst (str): Where the rewritten graph goes.
        atol (float): Largest output difference, relative to the largest
            output, allowed between the two graphs on a random input; past it
            the rewrite is refused (``RuntimeError``).

    Returns:
        dict: ``space_to_depth`` (whether the stem was rewritten),
        ``padded`` (the number of convolutions whose output channels were
        padded) and ``max_diff`` (the relative difference measured).
    """
    import os

    import onnx
    import onnxruntime as ort
    model = onnx.load(src)
    graph = model.graph
    init = {i.name: i for i in graph.initializer}
    s2d = _space_to_depth_stem(graph, init)
    convs = {n.output[0] for n in graph.node if n.op_type == 'Conv'}
    width = _pad_channels(graph, init)  # renames a padded graph output's producer
    del graph.value_info[:]
    onnx.checker.check_model(model)
    onnx.save(model, dst)
    dims = [d.dim_value or 2 for d in graph.input[0].type.tensor_type.shape.dim]
    x = np.random.default_rng(0).standard_normal(dims).astype(np.float32)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    ref, got = (ort.InferenceSession(p, opts, providers=['CPUExecutionProvider'])
                .run(None, {graph.input[0].name: x}) for p in (src, dst))
    diff = max(float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-12))
               for a, b in zip(ref, got))
    if not diff <= atol or any(a.shape != b.shape for a, b in zip(ref, got)):
        os.remove(dst)
        raise RuntimeError(f'{src}: the INT8-aligned graph differs from the float one '
                           f'({diff:.3g} of the largest output)')
    return dict(space_to_depth=s2d, padded=len(convs & set(width)), max_diff=diff)
