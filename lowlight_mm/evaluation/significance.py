"""Is pipeline B really better than pipeline A on the same clips?

Two prediction dumps (``tools/test.py --dump``) on the same clips are paired
clip by clip. The tools are:

* :func:`paired_bootstrap`: the accuracy difference B - A with a percentile
  interval from resampling clips (the same resample for both, so the pairing
  is kept), seeded;
* :func:`mcnemar_exact`: McNemar's exact test. Of the discordant clips, ``b``
  are right under A only and ``c`` under B only; under the null hypothesis of
  equal accuracy each discordant clip is a fair coin, so the two-sided p is
  ``scipy.stats.binomtest(b, b + c, 0.5).pvalue``;
* :func:`compare_predictions`: both, the confusion matrices and a per-class
  breakdown, as one JSON-ready dict.

numpy and scipy only.
"""
import pickle
from typing import Dict, List, Optional, Sequence

import numpy as np

from ..utils.cli import InputError
from .classification import classification_report, json_safe, row_normalise

__all__ = ['COMPARE_FORMAT', 'PredictionInputError', 'load_predictions', 'align_predictions',
           'mcnemar_exact', 'paired_bootstrap', 'compare_predictions', 'format_summary']

COMPARE_FORMAT = 'lowlight_mm.compare_pipelines/1'


class PredictionInputError(InputError):
    """A prediction dump that cannot be read, or two that do not pair up."""


def _scalar(v):
    if hasattr(v, 'detach'):
        v = v.detach().cpu().numpy()
    return int(np.asarray(v).reshape(-1)[0])


def load_predictions(path: str) -> Dict[str, np.ndarray]:
    """Read a ``tools/test.py --dump`` pickle of an action model.

    Args:
        path (str): the dump: a list of dicts, each with ``frame_dir`` (the
            clip), ``gt_label``, ``pred_score`` (K,) and optionally
            ``pred_label``.

    Returns:
        dict: ``frame_dir`` (N,) object array, ``label`` (N,) int64,
        ``pred`` (N,) int64 (argmax of the scores), ``score`` (N, K) float64.

    Raises:
        PredictionInputError: unreadable, a record without a clip id or
            label, a clip listed twice, scores of different lengths, a NaN or
            inf score (its argmax would be meaningless).
    """
    try:
        with open(path, 'rb') as f:
            data = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError,
            ModuleNotFoundError) as e:
        raise PredictionInputError(f'{path}: cannot read the prediction dump ({e})') from None
    if not isinstance(data, (list, tuple)) or not data:
        raise PredictionInputError(f'{path}: expected a non-empty list of predictions '
                                   '(tools/test.py --dump), got '
                                   f'{type(data).__name__}')
    dirs, labels, scores, seen = [], [], [], {}
    for i, rec in enumerate(data):
        if not isinstance(rec, dict) or 'pred_score' not in rec or 'gt_label' not in rec:
            raise PredictionInputError(f'{path}: record {i}: expected a dict with pred_score '
                                       'and gt_label')
        if 'frame_dir' not in rec:
            raise PredictionInputError(
                f"{path}: record {i}: no 'frame_dir' (the clip id); test with a config whose "
                "PackActionInputs has 'frame_dir' in meta_keys, as the ARID-5 config does")
        fd = str(rec['frame_dir'])
        if fd in seen:
            raise PredictionInputError(f'{path}: clip {fd!r} is listed twice (records '
                                       f'{seen[fd]} and {i})')
        seen[fd] = i
        s = rec['pred_score']
        s = s.detach().cpu().numpy() if hasattr(s, 'detach') else np.asarray(s)
        s = np.asarray(s, dtype=np.float64).reshape(-1)
        if scores and s.shape != scores[0].shape:
            raise PredictionInputError(f'{path}: record {i} ({fd}): {s.size} scores, the '
                                       f'first record has {scores[0].size}')
        bad = np.flatnonzero(~np.isfinite(s))
        if bad.size:  # argmax would take a NaN for the best class
            raise PredictionInputError(
                f'{path}: record {i} ({fd!r}): pred_score is {s[bad[0]]} for class '
                f'{bad[0]}; expected finite scores (was the model run diverged?)')
        dirs.append(fd)
        labels.append(_scalar(rec['gt_label']))
        scores.append(s)
    score = np.stack(scores)
    return dict(frame_dir=np.array(dirs, dtype=object), label=np.array(labels, np.int64),
                pred=score.argmax(axis=1).astype(np.int64), score=score)


def align_predictions(a: dict, b: dict, name_a: str = 'A', name_b: str = 'B') -> dict:
    """Put ``b`` in ``a``'s clip order; the clip sets and labels must agree.

    Returns:
        dict: ``b`` reordered like ``a``.

    Raises:
        PredictionInputError: naming the first clip (in ``a``'s order, then
            ``b``'s) found in one dump only, or whose label differs.
    """
    pos_b = {d: i for i, d in enumerate(b['frame_dir'])}
    in_a = set(a['frame_dir'])
    for i, d in enumerate(a['frame_dir']):
        if d not in pos_b:
            raise PredictionInputError(f'{name_a} and {name_b} are not on the same clips: clip '
                                       f'{d!r} (record {i} of {name_a}) is not in {name_b}')
    for i, d in enumerate(b['frame_dir']):
        if d not in in_a:
            raise PredictionInputError(f'{name_a} and {name_b} are not on the same clips: clip '
                                       f'{d!r} (record {i} of {name_b}) is not in {name_a}')
    order = np.array([pos_b[d] for d in a['frame_dir']], dtype=np.int64)
    out = {k: v[order] for k, v in b.items()}
    bad = np.flatnonzero(out['label'] != a['label'])
    if bad.size:
        i = int(bad[0])
        raise PredictionInputError(f'clip {a["frame_dir"][i]!r}: label {a["label"][i]} in '
                                   f'{name_a} but {out["label"][i]} in {name_b}')
    if out['score'].shape[1] != a['score'].shape[1]:
        raise PredictionInputError(f'{name_a} scores {a["score"].shape[1]} classes, '
                                   f'{name_b} {out["score"].shape[1]}')
    return out


def mcnemar_exact(correct_a, correct_b) -> dict:
    """McNemar's exact test on paired right/wrong outcomes.

    Args:
        correct_a (array-like): (N,) bool, clip right under A.
        correct_b (array-like): (N,) bool, clip right under B.

    Returns:
        dict: ``b`` (right under A only), ``c`` (right under B only),
        ``n_discordant`` (b + c) and ``p_value``, the exact two-sided
        binomial p of b successes in b + c fair trials (1.0 without
        discordant clips).
    """
    from scipy.stats import binomtest
    ca = np.asarray(correct_a, dtype=bool)
    cb = np.asarray(correct_b, dtype=bool)
    b = int(np.count_nonzero(ca & ~cb))
    c = int(np.count_nonzero(~ca & cb))
    p = 1.0 if b + c == 0 else float(binomtest(b, b + c, 0.5).pvalue)
    return dict(b=b, c=c, n_discordant=b + c, p_value=p)


def paired_bootstrap(correct_a, correct_b, n_boot: int = 10000, seed: int = 0,
                     level: float = 0.95, chunk: int = 1000) -> dict:
    """Percentile interval of the accuracy difference B - A over resampled clips.

    Every replicate draws N clip indices with replacement,
    ``numpy.random.default_rng(seed).integers(0, N, size=N)`` (replicates in
    order, from one generator), and takes both pipelines' accuracy on the
    same clips.

    Args:
        correct_a (array-like): (N,) bool, clip right under A.
        correct_b (array-like): (N,) bool, clip right under B.
        n_boot (int): replicates.
        seed (int): the generator's seed.
        level (float): the interval's coverage (0.95: 2.5th to 97.5th percentile).
        chunk (int): replicates drawn at once (memory only; the draws are the same).

    Returns:
        dict: ``estimate`` (observed B - A), ``low``, ``high``, ``level``,
        ``n_boot``, ``seed``, ``std`` (of the replicates).
    """
    ca = np.asarray(correct_a, dtype=np.float64)
    cb = np.asarray(correct_b, dtype=np.float64)
    n = ca.size
    if n == 0 or cb.size != n:
        raise ValueError(f'need two equal, non-empty outcome vectors, got {ca.size} and '
                         f'{cb.size}')
    d = cb - ca
    rng = np.random.default_rng(seed)
    reps = np.empty(n_boot)
    for start in range(0, n_boot, chunk):
        k = min(chunk, n_boot - start)
        idx = rng.integers(0, n, size=(k, n))
        reps[start:start + k] = d[idx].mean(axis=1)
    alpha = (1 - level) / 2
    low, high = np.percentile(reps, [100 * alpha, 100 * (1 - alpha)])
    return dict(estimate=float(d.mean()), low=float(low), high=float(high), level=level,
                n_boot=int(n_boot), seed=int(seed), std=float(reps.std()))


def compare_predictions(a: dict, b: dict, names: Sequence[str] = ('A', 'B'),
                        classes: Optional[Sequence[str]] = None, n_boot: int = 10000,
                        seed: int = 0, level: float = 0.95) -> dict:
    """Everything ``compare_pipelines.py`` reports, as a JSON-ready dict.

    Args:
        a, b (dict): from :func:`load_predictions`, ``b`` aligned to ``a``.
        names (Sequence[str]): the two pipelines' names.
        classes (Sequence[str], optional): K class names.
        n_boot, seed, level: see :func:`paired_bootstrap`.

    Returns:
        dict: keys documented in docs/evaluation.md.
    """
    na, nb = names
    k = a['score'].shape[1]
    classes = [str(c) for c in classes] if classes is not None else [str(i) for i in range(k)]
    if len(classes) != k:
        raise PredictionInputError(f'{len(classes)} class names for {k} classes of scores')
    ra = classification_report(a['label'], a['pred'], k, classes)
    rb = classification_report(b['label'], b['pred'], k, classes)
    ca, cb = a['pred'] == a['label'], b['pred'] == b['label']
    per_class: List[dict] = []
    for j, cls in enumerate(classes):
        m = a['label'] == j
        entry = dict(name=cls, n_clips=int(m.sum()),
                     accuracy={na: ra['per_class'][cls], nb: rb['per_class'][cls]})
        if m.any():
            mc = mcnemar_exact(ca[m], cb[m])
            entry.update(difference=float(cb[m].mean() - ca[m].mean()), mcnemar=mc)
        else:
            entry.update(difference=None, mcnemar=None)
        per_class.append(entry)
    return json_safe(dict(
        format=COMPARE_FORMAT, names=[na, nb], n_clips=int(a['label'].size), classes=classes,
        accuracy={na: ra['top1'], nb: rb['top1']},
        mean_class_accuracy={na: ra['mean_class'], nb: rb['mean_class']},
        difference=dict(of=f'{nb} - {na}',
                        **paired_bootstrap(ca, cb, n_boot=n_boot, seed=seed, level=level)),
        mcnemar=dict(test='exact, two-sided: binomtest(b, b + c, 0.5)',
                     b_means=f'right under {na} only', c_means=f'right under {nb} only',
                     **mcnemar_exact(ca, cb)),
        per_class=per_class,
        confusion={na: ra['confusion'].tolist(), nb: rb['confusion'].tolist()},
        confusion_percent={na: row_normalise(ra['confusion']).round(2).tolist(),
                           nb: row_normalise(rb['confusion']).round(2).tolist()}))


def _p(v):
    return '-' if v is None or v != v else f'{100 * v:.2f}'


def format_summary(doc: dict) -> str:
    """A short markdown summary of :func:`compare_predictions`'s result."""
    na, nb = doc['names']
    d, mc = doc['difference'], doc['mcnemar']
    lines = [f'# {nb} vs {na} on {doc["n_clips"]} clips', '',
             f'| | {na} | {nb} |', '|---|---:|---:|',
             f'| top-1 (%) | {_p(doc["accuracy"][na])} | {_p(doc["accuracy"][nb])} |',
             f'| mean class accuracy (%) | {_p(doc["mean_class_accuracy"][na])} | '
             f'{_p(doc["mean_class_accuracy"][nb])} |', '',
             f'Difference {nb} - {na}: {100 * d["estimate"]:+.2f} points, '
             f'{100 * d["level"]:.0f}% paired bootstrap interval '
             f'[{100 * d["low"]:+.2f}, {100 * d["high"]:+.2f}] ({d["n_boot"]} resamples of '
             f'the clips, seed {d["seed"]}).', '',
             f'McNemar exact test: {mc["b"]} clips right under {na} only, {mc["c"]} under '
             f'{nb} only; two-sided p = {mc["p_value"]:.4g}.', '',
             f'| class | clips | {na} (%) | {nb} (%) | {na} only | {nb} only | p |',
             '|---|---:|---:|---:|---:|---:|---:|']
    for e in doc['per_class']:
        m = e['mcnemar']
        b, c, p = (m['b'], m['c'], f'{m["p_value"]:.3g}') if m else ('-', '-', '-')
        lines.append(f'| {e["name"]} | {e["n_clips"]} | {_p(e["accuracy"][na])} | '
                     f'{_p(e["accuracy"][nb])} | {b} | {c} | {p} |')
    if doc.get('figure'):
        lines += ['', f'Confusion matrices: {doc["figure"]}']
    return '\n'.join(lines) + '\n'
