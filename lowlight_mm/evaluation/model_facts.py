"""What a model's config and its published checkpoint say, for a metafile entry.

:func:`config_metadata` builds the model (torch and the config's mm* stack,
imported when called) to count its parameters and FLOPs, and reads the
schedule and training data from the config training ran with (the
checkpoint's ``meta.cfg``, read as data). :func:`checkpoint_facts` hashes a
published checkpoint and checks its name. :mod:`.metafile` writes both into
an entry.
"""
import os.path as osp
import re

from ..utils.cli import InputError
from ..utils.pipelines import find_pipeline, find_transform, iter_datasets

__all__ = ['config_metadata', 'checkpoint_facts']

# V (joints) of mmaction2's skeleton graph layouts, for the FLOPs input.
_GRAPH_JOINTS = {'coco': 17, 'openpose': 18, 'nturgb+d': 25}


def _build_model(cfg):
    import importlib

    from mmengine.registry import DefaultScope
    scope = cfg.get('default_scope', 'mmpose')
    registry = importlib.import_module(f'{scope}.registry')
    with DefaultScope.overwrite_default_scope(scope):
        return registry.MODELS.build(cfg.model).eval()


def _find_transform(pipeline, name):
    i = find_transform(pipeline, name)
    return None if i is None else pipeline[i]


def _test_pipeline(cfg):
    """The test dataset's pipeline (through dataset wrappers), else ``val/test_pipeline``."""
    test_ds = cfg.get('test_dataloader', {}).get('dataset', {})
    try:
        pipeline = find_pipeline(test_ds)[1]
    except KeyError:
        pipeline = None
    return pipeline or cfg.get('val_pipeline') or cfg.get('test_pipeline')


def _flops_input(cfg):
    """The one-sample input that FLOPs are counted on, or (None, reason)."""
    import torch
    scope = cfg.get('default_scope')
    pipeline = _test_pipeline(cfg)
    if scope == 'mmpose':
        affine = _find_transform(pipeline, 'TopdownAffine')
        if affine is None:
            return None, 'no TopdownAffine in the test pipeline to take the input size from'
        w, h = affine['input_size']
        return (torch.zeros(1, 3, h, w), None), None
    if scope == 'mmaction':
        frames = _find_transform(pipeline, 'UniformSampleFrames')
        fmt = _find_transform(pipeline, 'FormatGCNInput')
        layout = cfg.model.get('backbone', {}).get('graph_cfg', {}).get('layout')
        if frames is None or fmt is None or layout not in _GRAPH_JOINTS:
            return None, ('the test pipeline lacks UniformSampleFrames/FormatGCNInput or the '
                          'graph layout is unknown')
        c = cfg.model.backbone.get('in_channels', 3)
        x = torch.zeros(1, frames.get('num_clips', 1), fmt.get('num_person', 2),
                        frames['clip_len'], _GRAPH_JOINTS[layout], c)
        return (x, None), None
    return None, f'no FLOPs input rule for default_scope {scope!r}'


def _measure_flops(model, cfg):
    """FLOPs (multiply-accumulates, mmengine's/fvcore's convention) of one sample."""
    inputs, reason = _flops_input(cfg)
    if inputs is None:
        return None, None, reason
    try:
        import torch
        from mmengine.analysis import FlopAnalyzer
        analyzer = FlopAnalyzer(model, inputs)
        analyzer.unsupported_ops_warnings(False)
        analyzer.uncalled_modules_warnings(False)
        with torch.no_grad():
            flops = int(analyzer.total())
    except Exception as e:  # tracing fails on some ops; the entry goes without FLOPs
        return None, None, f'mmengine.analysis failed: {type(e).__name__}: {e}'
    return flops, 'x'.join(str(d) for d in inputs[0].shape), None


def _training_cfg(config, checkpoint_meta, checkpoint=None, config_fallback=False):
    """The config training actually ran with: the checkpoint's ``meta.cfg``.

    Returns:
        tuple[Config, str | None]: the config, and a note when the config
        file stands in for a named checkpoint's (a URL, or ``config_fallback``).

    Raises:
        InputError: the checkpoint's meta has no usable ``cfg`` and
            ``config_fallback`` is off; the config file may differ from what
            training ran (command-line overrides, a later edit).
    """
    from mmengine.config import Config

    from ..utils.config_text import literal_config
    if checkpoint_meta is None:  # no checkpoint, or a URL that is not read here
        return config, None if checkpoint is None else (
            f'training facts read from the config file ({checkpoint} is not read here)')
    text = checkpoint_meta.get('cfg')
    if not text:
        why = "its meta has no 'cfg'"
    else:
        try:
            # read as data, never run: a checkpoint is someone else's file
            return Config(literal_config(text)), None
        except ValueError as e:
            why = f"its meta.cfg cannot be parsed as plain config data ({e})"
    if not config_fallback:
        raise InputError(f'checkpoint {checkpoint or "(meta given)"}: {why}, so the config '
                         'training ran with is unknown; pass config_fallback=True '
                         '(--config-fallback) to describe it by the config file')
    return config, f'training facts read from the config file: the checkpoint {why}'


def _dataset_name(ds):
    """'<type> <data_root><ann_file>' of one dataset config, or None."""
    where = (ds.get('data_root') or '') + (ds.get('ann_file') or '')
    mode = f"(mode={ds['mode']!r})" if isinstance(ds.get('mode'), str) else None
    return ' '.join(filter(None, (ds.get('type'), where, mode))) or None


def _dataset_names(ds):
    """The names of a (possibly wrapped) training dataset's datasets, joined by ' + '."""
    if ds is None:
        return None
    return ' + '.join(filter(None, (_dataset_name(d) for _, d in iter_datasets(ds)))) or None


def config_metadata(config, checkpoint_meta=None, flops=True, checkpoint=None,
                    config_fallback=False):
    """Metadata measured from a config: architecture, schedule, parameters, FLOPs.

    Args:
        config (str | mmengine.Config): the model's config.
        checkpoint_meta (dict, optional): the published checkpoint's ``meta``;
            its ``epoch`` and ``cfg`` (the config training ran with, command
            line overrides included) take precedence over the config file.
        flops (bool): count FLOPs with mmengine.analysis.
        checkpoint (str, optional): the checkpoint's name, for messages.
        config_fallback (bool): when ``checkpoint_meta`` has no usable
            ``cfg``, read the training facts from ``config`` (with a note)
            instead of raising.

    Returns:
        tuple[dict, list[str]]: the Metadata fields and notes on what was
        omitted and why.

    Raises:
        InputError: ``checkpoint_meta`` has no usable ``cfg`` and
            ``config_fallback`` is off.
    """
    from mmengine.config import Config
    cfg = Config.fromfile(config) if isinstance(config, str) else config
    train_cfg, note = _training_cfg(cfg, checkpoint_meta, checkpoint, config_fallback)
    notes = [note] if note else []
    model_cfg = cfg.model
    arch = [model_cfg.get(part, {}).get('type') for part in ('backbone', 'neck', 'head',
                                                              'cls_head')]
    md = {'Architecture': [a for a in arch if a]}
    loader = train_cfg.get('train_dataloader') or {}
    data = _dataset_names(loader.get('dataset'))
    if data:
        md['Training Data'] = data
    loop = train_cfg.get('train_cfg') or {}
    meta = checkpoint_meta or {}
    if loop.get('type') == 'IterBasedTrainLoop' or 'max_iters' in loop:
        # An iteration-based run has no epochs (mmengine still saves epoch=0).
        iters = meta.get('iter', loop.get('max_iters'))
        if iters is not None:
            md['Iterations'] = int(iters)
    else:
        epochs = meta.get('epoch', loop.get('max_epochs'))
        if epochs is not None:
            md['Epochs'] = int(epochs)
    if loader.get('batch_size') is not None:
        md['Batch Size'] = int(loader['batch_size'])

    model = _build_model(cfg)
    md['Parameters'] = int(sum(p.numel() for p in model.parameters()))
    if flops:
        n, shape, reason = _measure_flops(model, cfg)
        if n is None:
            notes.append(f'FLOPs omitted: {reason}')
        else:
            md['FLOPs'] = n
            md['FLOPs Input'] = shape
    return md, notes


def checkpoint_facts(checkpoint, sha256):
    """(Weights, sha256, meta) of a published checkpoint path or URL."""
    from ..checkpoint import expected_hash_prefix, file_sha256, load_checkpoint_file
    if '://' in checkpoint:
        if not sha256:
            raise InputError(f'{checkpoint}: a URL needs --sha256 (the full digest '
                             'publish_model.py printed)')
        meta = None
    else:
        if not osp.isfile(checkpoint):
            raise InputError(f'{checkpoint}: no such checkpoint file')
        ckpt = load_checkpoint_file(checkpoint)  # verifies the name's hash first
        actual = file_sha256(checkpoint)
        if sha256 and sha256 != actual:
            raise InputError(f'{checkpoint}: sha256 is {actual}, not the given {sha256}')
        sha256 = actual
        meta = ckpt.get('meta') if isinstance(ckpt, dict) else None
    if not re.fullmatch(r'[0-9a-f]{64}', sha256 or ''):
        raise InputError(f'{checkpoint}: {sha256!r} is not a full sha256 hex digest')
    promised = expected_hash_prefix(checkpoint)
    if promised is None:
        raise InputError(f'{checkpoint}: not a published name (..._<date>-<sha8>.pth); '
                         'publish it with tools/model_converters/publish_model.py')
    if not sha256.startswith(promised):
        raise InputError(f'{checkpoint}: name promises sha256 {promised}..., given {sha256}')
    return checkpoint, sha256, meta
