"""Keypoint confidences from every format the method meets, through one loader.

:func:`load_keypoint_scores` reads

- MMAction2 skeleton annotation pickles (``dict(split=..., annotations=[...])``
  or a bare list of annotations): every ``keypoint_score`` array (M, T, V);
- AlphaPose result JSON (the third value of every keypoint triple) and MMPose
  predictions (inferencer JSON, a folder of per-image JSON,
  ``tools/test.py --dump`` pickles), both through the bridge's readers
  (:func:`lowlight_mm.bridge.read_alphapose` / ``read_mmpose``), so
  that there is one parser per format in the package;
- plain ``.npy`` arrays of scores (any shape).

One ``nan_policy`` applies to every format: a score that is NaN/inf or
outside [0, 1] either stops the load (``'raise'``, the default: the error
names the file and the counts) or is dropped and counted
(``'omit'``: :attr:`ScoreSource.n_invalid`). It is never turned into a 0,
which the bridge does for the skeleton arrays (so the AlphaPose and MMPose
scores are taken from :attr:`~lowlight_mm.bridge.Detections.raw_scores`).

Pickles are loaded with :mod:`pickle`, as MMAction2 itself loads annotation
files: only read pickles you trust.
"""
from __future__ import annotations

import dataclasses
import os.path as osp
import pickle
from typing import List, Optional, Sequence, Union

import numpy as np

from ..bridge.parsing import BridgeInputError
from ..bridge.readers import read_mmpose, read_poses
from .common import EmptyScoresError, ThresholdError

__all__ = ['KeypointScores', 'ScoreSource', 'ScoreInputError', 'load_keypoint_scores']


class ScoreInputError(ThresholdError):
    """A score file that cannot be read; the message names the file and record."""


@dataclasses.dataclass
class ScoreSource:
    """What one input contributed.

    Attributes:
        path (str): the file (or folder).
        format (str): 'mmaction_pkl', 'alphapose_json', 'mmpose_json',
            'mmpose' (a --dump pickle or a folder) or 'npy'.
        n_scores (int): the valid scores it gave.
        n_videos (int | None): the videos it holds: the annotations of an
            MMAction2 pickle, 1 for a pose-result file or folder (one video's
            predictions, as the bridge reads them), None for ``.npy``.
        n_invalid (int): NaN/inf or out-of-range scores dropped
            (``nan_policy='omit'``).
    """

    path: str
    format: str
    n_scores: int
    n_videos: Optional[int]
    n_invalid: int = 0


@dataclasses.dataclass
class KeypointScores:
    """Scores gathered from one or more inputs.

    Attributes:
        scores (np.ndarray): (N,) float32 confidences, inputs in order.
        sources (list[ScoreSource]): one entry per input.
    """

    scores: np.ndarray
    sources: List[ScoreSource]

    @property
    def n(self) -> int:
        return int(self.scores.size)

    @property
    def n_invalid(self) -> int:
        """The invalid scores dropped, over every input."""
        return int(sum(s.n_invalid for s in self.sources))

    @property
    def n_videos(self) -> Optional[int]:
        """The total number of videos, or None when an input cannot tell."""
        counts = [s.n_videos for s in self.sources]
        return None if any(c is None for c in counts) else int(sum(counts))

    def __array__(self, dtype=None, copy=None):
        return self.scores if dtype is None else self.scores.astype(dtype)

    def summary_line(self) -> str:
        """'N keypoint scores from M videos (k input(s)); j invalid omitted'."""
        videos = f' from {self.n_videos} videos' if self.n_videos is not None else ''
        omitted = f'; {self.n_invalid} invalid omitted' if self.n_invalid else ''
        return f'{self.n} keypoint scores{videos} ({len(self.sources)} input(s)){omitted}'

    def require_scores(self, hint: str = '') -> 'KeypointScores':
        """``self``, or :class:`EmptyScoresError` when no score was read.

        The message names every input and what it held (format, videos,
        invalid scores omitted), so the user sees which file was empty;
        ``hint`` (e.g. the option that keeps padded persons) is appended.
        """
        if self.n:
            return self
        parts = []
        for src in self.sources:
            facts = [src.format]
            if src.n_videos is not None:
                facts.append(f"{src.n_videos} video{'' if src.n_videos == 1 else 's'}")
            if src.n_invalid:
                facts.append(f'{src.n_invalid} invalid omitted')
            parts.append(f"{src.path} ({', '.join(facts)})")
        raise EmptyScoresError(f"{', '.join(parts)}: no keypoint scores to fit a threshold to"
                               + (f'; {hint}' if hint else ''))


def _mmaction_scores(path, annotations, skip_padding):
    parts = []
    for i, ann in enumerate(annotations):
        if not isinstance(ann, dict):
            raise ScoreInputError(f'{path}: annotation {i}: expected a dict, got '
                                  f'{type(ann).__name__}')
        if 'keypoint_score' not in ann:
            raise ScoreInputError(
                f"{path}: annotation {i} ({ann.get('frame_dir', '?')}): no 'keypoint_score' "
                '(expected an (M, T, V) array of 2-D keypoint confidences)')
        s = np.asarray(ann['keypoint_score'])
        if s.ndim != 3 or s.dtype.kind not in 'fiu':
            raise ScoreInputError(
                f"{path}: annotation {i} ({ann.get('frame_dir', '?')}): 'keypoint_score' "
                f'must be a numeric (M, T, V) array, got {s.dtype} {s.shape}')
        if skip_padding and s.size:
            # A person-frame whose every joint scores exactly 0 is padding (a
            # person absent from that frame), not V detections of confidence 0.
            s = s[np.any(s != 0, axis=-1)]
        parts.append(s.reshape(-1).astype(np.float32))
    return parts


def _load_pickle(path):
    try:
        with open(path, 'rb') as f:
            return pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError,
            ModuleNotFoundError) as e:
        raise ScoreInputError(f'{path}: cannot read the pickle ({e})') from None


def _is_mmaction(data):
    if isinstance(data, dict):
        return 'annotations' in data
    return (isinstance(data, (list, tuple)) and len(data) > 0 and isinstance(data[0], dict)
            and 'keypoint_score' in data[0])


def _from_detections(read, path, coco17):
    try:
        det = read(path)
    except BridgeInputError as e:
        raise ScoreInputError(str(e)) from None
    if coco17 and len(det):
        det = det.to_coco17()
    # The scores as read: the bridge zeroes invalid ones for the skeleton.
    return det.raw_scores.reshape(-1).astype(np.float32, copy=False)


def _apply_policy(path, s, nan_policy):
    """``s`` without its NaN/inf and out-of-range values, or an error.

    Returns:
        tuple[np.ndarray, int]: the valid scores and how many were dropped.
    """
    with np.errstate(invalid='ignore'):
        ok = (s >= 0) & (s <= 1)  # False for NaN
    n_bad = int(s.size - np.count_nonzero(ok))
    if not n_bad:
        return s, 0
    if nan_policy == 'raise':
        n_nan = int(np.count_nonzero(~np.isfinite(s)))
        first = int(np.flatnonzero(~ok)[0])
        raise ScoreInputError(
            f'{path}: {n_bad} of {s.size} keypoint scores are NaN/inf or outside '
            f'[0, 1] ({n_nan} NaN/inf, {n_bad - n_nan} out of range; the first is '
            f'score {first}, {s[first]!r}); pass nan_policy=\'omit\' '
            '(--nan-policy omit) to drop them')
    return s[ok], n_bad


def _json_kind(path):
    # Only for the report: MMPose writes 'keypoint_scores', AlphaPose does not.
    with open(path, encoding='utf-8', errors='replace') as f:
        head = f.read(1 << 16)
    return 'mmpose_json' if '"keypoint_scores"' in head else 'alphapose_json'


def _load_one(path, skip_padding, coco17, nan_policy):
    s, src = _read_one(path, skip_padding, coco17)
    s, src.n_invalid = _apply_policy(src.path, s, nan_policy)
    src.n_scores = int(s.size)
    return s, src


def _read_one(path, skip_padding, coco17):
    p = str(path)
    if not osp.exists(p):
        raise ScoreInputError(f'{p}: no such file or folder')
    if osp.isdir(p):
        s = _from_detections(read_mmpose, p, coco17)
        return s, ScoreSource(p, 'mmpose', int(s.size), 1)
    ext = osp.splitext(p)[1].lower()
    if ext == '.npy':
        try:
            a = np.load(p, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise ScoreInputError(f'{p}: cannot read the .npy array ({e})') from None
        if a.dtype.kind not in 'fiu':
            raise ScoreInputError(f'{p}: expected a numeric array of scores, got {a.dtype}')
        s = a.reshape(-1).astype(np.float32)
        return s, ScoreSource(p, 'npy', int(s.size), None)
    if ext in ('.pkl', '.pickle'):
        data = _load_pickle(p)
        if _is_mmaction(data):
            anns = data['annotations'] if isinstance(data, dict) else data
            if not isinstance(anns, (list, tuple)):
                raise ScoreInputError(f"{p}: 'annotations' must be a list, got "
                                      f'{type(anns).__name__}')
            parts = _mmaction_scores(p, anns, skip_padding)
            s = np.concatenate(parts) if parts else np.zeros(0, np.float32)
            return s, ScoreSource(p, 'mmaction_pkl', int(s.size), len(anns))
        s = _from_detections(read_mmpose, p, coco17)
        return s, ScoreSource(p, 'mmpose', int(s.size), 1)
    if ext == '.json':
        s = _from_detections(read_poses, p, coco17)  # tells the two tools apart
        return s, ScoreSource(p, _json_kind(p), int(s.size), 1)
    raise ScoreInputError(f'{p}: unknown score file type {ext!r}; expected an MMAction2 '
                          'annotation .pkl, an AlphaPose or MMPose .json, an MMPose '
                          '--dump .pkl, a folder of MMPose .json files, or a .npy array')


def load_keypoint_scores(path_or_paths: Union[str, Sequence[str]], skip_padding=True,
                         coco17=True, progress=False,
                         nan_policy='raise') -> KeypointScores:
    """Gather keypoint confidences from files of any supported format.

    Args:
        path_or_paths (str | Sequence[str]): one input or several.
        skip_padding (bool): in MMAction2 pickles, leave out person-frames
            whose scores are all 0 (padding for an absent person).
        coco17 (bool): for AlphaPose/MMPose results in a wider layout
            (Halpe-26, OpenPose-18 with its synthetic neck, WholeBody), keep
            only the 17 COCO joints that the skeleton models see.
        progress (bool): show a progress bar over the inputs.
        nan_policy (str): 'raise' on a NaN/inf or out-of-range score, or
            'omit' to drop (and count) them; the same for every format.

    Returns:
        KeypointScores: (N,) float32 scores and the per-input counts.

    Raises:
        ScoreInputError: a missing, unreadable or malformed input (the message
            names the file and the record), or invalid scores with
            ``nan_policy='raise'``.
    """
    if nan_policy not in ('raise', 'omit'):
        raise ScoreInputError(f"nan_policy must be 'raise' or 'omit', got {nan_policy!r}")
    paths = [path_or_paths] if isinstance(path_or_paths, (str, bytes)) or hasattr(
        path_or_paths, '__fspath__') else list(path_or_paths)
    if not paths:
        raise ScoreInputError('no score files given')
    it = paths
    if progress and len(paths) > 1:
        from tqdm import tqdm
        it = tqdm(paths, desc='reading scores', unit='file')
    parts, sources = [], []
    for p in it:
        s, src = _load_one(p, skip_padding, coco17, nan_policy)
        parts.append(s)
        sources.append(src)
    return KeypointScores(np.concatenate(parts), sources)
