"""Drawing a confusion figure leaves the caller's matplotlib state alone."""
import matplotlib
import numpy as np

from lowlight_mm.evaluation.confusion import plot_confusion, plot_confusions


def test_confusion_figure_keeps_the_callers_backend_and_opens_no_pyplot_figure(tmp_path):
    import cv2
    import matplotlib.pyplot as plt
    saved = matplotlib.rcParams['backend']
    try:
        # A non-Agg backend that works headless, as a notebook's would be.
        matplotlib.use('svg')
        backend, rc_backend = matplotlib.get_backend(), matplotlib.rcParams['backend']
        assert backend.lower() == 'svg'
        assert plt.get_fignums() == []
        out = str(tmp_path / 'cm.png')
        m = np.array([[5, 0], [1, 3]])
        plot_confusions([m, m.T], ['sit down', 'stand up'], out, ['A', 'B'])
        plot_confusion(m, ['sit down', 'stand up'], str(tmp_path / 'one.png'))
        assert matplotlib.get_backend() == backend
        assert matplotlib.rcParams['backend'] == rc_backend
        assert plt.get_fignums() == []
        with open(out, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'  # still a PNG, not SVG
        img = cv2.imread(out)
        assert img is not None and img.shape[1] > img.shape[0]
    finally:
        plt.close('all')
        matplotlib.use(saved)
