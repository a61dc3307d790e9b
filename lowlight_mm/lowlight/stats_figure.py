"""The figure of a footage's statistics: luminance histogram and noise-level curve.

``tools/analysis/image_stats.py`` draws it beside the stats JSON
(:func:`lowlight_mm.lowlight.stats.image_stats`). matplotlib is imported
when drawing (the Agg back-end).
"""
import io

import numpy as np

__all__ = ['stats_figure_png']


def stats_figure_png(stats, title):
    """The figure: luminance histogram (left), noise std vs intensity (right).

    Args:
        stats (dict): from :func:`lowlight_mm.lowlight.stats.image_stats`.
        title (str): the figure's title.

    Returns:
        bytes: PNG.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110)
    h = np.asarray(stats['histogram'])
    x = (np.arange(len(h)) + 0.5) / len(h)
    a.bar(x, h, width=1.0 / len(h), color='0.35')
    m = ', '.join(f'{v:.3f}' for v in stats['mean'])
    s = ', '.join(f'{v:.3f}' for v in stats['std'])
    a.set(xlabel='luma (Rec. 601), full scale 1', ylabel='fraction of pixels',
          xlim=(0, 1), title=f'mean RGB {m}\nstd RGB {s}')
    a.title.set_fontsize(9)
    nc = stats['noise_curve']
    pts = [(i, v) for i, v in zip(nc['intensity'], nc['sigma'])
           if i is not None and v is not None]
    if pts:
        xi, yi = zip(*pts)
        b.plot(xi, yi, 'o-', color='C3', ms=4)
        b.set_ylim(0, max(yi) * 1.15)
    b.set(xlabel='intensity (5x5 local mean), full scale 1',
          ylabel='noise std, full scale 1', xlim=(0, 1),
          title='noise level (Immerkaer 1996, flat pixels)')
    b.title.set_fontsize(9)
    b.grid(alpha=0.3)
    fig.suptitle(f'{title} ({stats["frames"]} frames)', fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format='png')
    plt.close(fig)
    return buf.getvalue()
