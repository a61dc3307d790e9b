"""Confusion-matrix figures: row-normalised percentages with class names.

matplotlib (a runtime requirement of the package) draws them through its
object-oriented API on an Agg canvas: no display is needed, and neither the
process's pyplot backend nor pyplot's figure registry is touched. One figure
holds one matrix or several side by side (the paper's Fig. 4 has M_b's and
M_a's).
"""
from typing import Optional, Sequence

import numpy as np

from .classification import row_normalise

__all__ = ['plot_confusion', 'plot_confusions']


def plot_confusions(matrices: Sequence, class_names: Sequence[str], out_file: str,
                    titles: Optional[Sequence[str]] = None, dpi: int = 150) -> str:
    """Write one PNG with the row-normalised confusion matrices side by side.

    Args:
        matrices (Sequence[array-like]): each (K, K) counts, rows true.
        class_names (Sequence[str]): K names, in label order.
        out_file (str): the PNG to write (atomically).
        titles (Sequence[str], optional): one title per matrix.
        dpi (int): resolution.

    Returns:
        str: ``out_file``.
    """
    # No pyplot and no matplotlib.use(): a caller's backend (a notebook's)
    # stays as it was and nothing is left open in pyplot's registry.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..fileio import atomic_path

    mats = [np.asarray(m) for m in matrices]
    k = len(class_names)
    for m in mats:
        if m.shape != (k, k):
            raise ValueError(f'a confusion matrix of shape {m.shape} for {k} class names')
    titles = list(titles) if titles is not None else [''] * len(mats)
    size = 1.0 + 0.75 * k
    fig = Figure(figsize=(size * len(mats) + 0.8, size + 0.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(mats), squeeze=False)
    for n, (ax, m, title) in enumerate(zip(axes[0], mats, titles)):
        pct = row_normalise(m)
        im = ax.imshow(pct, cmap='Blues', vmin=0, vmax=100)
        for i in range(k):
            for j in range(k):
                ax.text(j, i, f'{pct[i, j]:.1f}', ha='center', va='center', fontsize=8,
                        color='white' if pct[i, j] > 60 else 'black')
        ax.set_xticks(range(k), class_names, rotation=45, ha='right')
        # The panels share their rows: names and label on the first only.
        ax.set_yticks(range(k), class_names if n == 0 else [''] * k)
        ax.set_xlabel('predicted')
        if n == 0:
            ax.set_ylabel('true')
        acc = 100.0 * np.trace(m) / m.sum() if m.sum() else float('nan')
        ax.set_title(f'{title} (top-1 {acc:.2f}%)' if title else f'top-1 {acc:.2f}%',
                     fontsize=10)
    fig.colorbar(im, ax=list(axes[0]), fraction=0.046 / len(mats), pad=0.04, label='% of row')
    with atomic_path(out_file) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches='tight', format='png')
    return out_file


def plot_confusion(matrix, class_names: Sequence[str], out_file: str, title: str = '',
                   dpi: int = 150) -> str:
    """One confusion matrix as a PNG; see :func:`plot_confusions`."""
    return plot_confusions([matrix], class_names, out_file, [title], dpi)
