"""Finding a dataset config's pipeline, and a transform in it, through dataset wrappers.

Works on any dict-like config (plain dicts, mmengine ``Config``/``ConfigDict``):
it only uses ``in``, ``[]`` and ``.get``. Stdlib only.

A dataset wrapper is a dataset config without a ``pipeline`` of its own that
holds ``dataset=`` (``RepeatDataset``, ``ClassBalancedDataset``, mmaction's
``RepeatAugDataset``...) or ``datasets=`` (``ConcatDataset``). The datasets
it wraps are walked depth first, in order.
"""
from typing import Any, Iterator, Optional, Tuple

__all__ = ['iter_datasets', 'find_pipeline', 'find_transform', 'transform_type', 'model_test_pipeline']

Path = Tuple[Any, ...]


def iter_datasets(dataset_cfg, path: Path = ()) -> Iterator[Tuple[Path, Any]]:
    """Each dataset config inside ``dataset_cfg``'s wrappers, with its key path.

    Args:
        dataset_cfg (Mapping): a dataset config, wrapped or not.
        path (tuple): the key path of ``dataset_cfg`` itself (prefixed to
            every path returned).

    Yields:
        tuple: ``(path, cfg)``: the keys from ``dataset_cfg`` to an innermost
        dataset config (``()`` for ``dataset_cfg`` itself; e.g.
        ``('datasets', 1, 'dataset')``), and that config.
    """
    if 'pipeline' not in dataset_cfg:
        if 'datasets' in dataset_cfg:
            for i, inner in enumerate(dataset_cfg['datasets']):
                yield from iter_datasets(inner, path + ('datasets', i))
            return
        if 'dataset' in dataset_cfg:
            yield from iter_datasets(dataset_cfg['dataset'], path + ('dataset',))
            return
    yield path, dataset_cfg


def find_pipeline(dataset_cfg) -> Tuple[Path, Any]:
    """The pipeline of the first dataset (depth first) in ``dataset_cfg`` that has one.

    Returns:
        tuple: ``(path, pipeline)``: the key path of the dataset that holds it
        (see :func:`iter_datasets`) and its ``pipeline``.

    Raises:
        KeyError: no dataset inside has a ``pipeline``.
    """
    for path, cfg in iter_datasets(dataset_cfg):
        if 'pipeline' in cfg:
            return path, cfg['pipeline']
    raise KeyError('pipeline')


def transform_type(t) -> str:
    """A transform's type without its registry scope: ``'mmpose.TopdownAffine'`` and
    ``'TopdownAffine'`` are both ``'TopdownAffine'``."""
    return str(t.get('type', '')).split('.')[-1]


def find_transform(pipeline, name: str) -> Optional[int]:
    """Index of the first transform of type ``name`` in ``pipeline``, or None.

    A registry scope in the type (``'mmpose.TopdownAffine'``) names the same
    transform as the bare name.
    """
    for i, t in enumerate(pipeline or []):
        if transform_type(t) == name:
            return i
    return None


def model_test_pipeline(cfg):
    """A model config's test pipeline: :func:`find_pipeline` of its ``test_dataloader.dataset``."""
    return find_pipeline(cfg['test_dataloader']['dataset'])[1]
