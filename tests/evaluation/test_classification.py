"""lowlight_mm.evaluation.classification and .confusion, on hand-worked cases."""
import numpy as np
import pytest

from lowlight_mm.evaluation.classification import (classification_report, confusion_matrix,
                                                   row_normalise)


def test_report_by_hand():
    # 3 classes; class 0: 3 clips, 2 right; class 1: 1 clip, right; class 2: 2 clips, 0 right
    labels = [0, 0, 0, 1, 2, 2]
    preds = [0, 1, 0, 1, 0, 1]
    rep = classification_report(labels, preds, 3, ['a', 'b', 'c'])
    assert rep['confusion'].tolist() == [[2, 1, 0], [0, 1, 0], [1, 1, 0]]
    assert rep['top1'] == pytest.approx(3 / 6)
    assert rep['per_class'] == {'a': pytest.approx(2 / 3), 'b': 1.0, 'c': 0.0}
    assert rep['mean_class'] == pytest.approx((2 / 3 + 1 + 0) / 3)
    assert rep['support'] == {'a': 3, 'b': 1, 'c': 2} and rep['num_clips'] == 6


def test_class_without_clips_is_left_out_of_the_mean():
    rep = classification_report([0, 0, 1], [0, 1, 1], 3)
    assert np.isnan(rep['per_class']['2'])
    assert rep['mean_class'] == pytest.approx((0.5 + 1.0) / 2)


def test_row_normalise_and_errors():
    pct = row_normalise([[1, 3], [0, 0]])
    assert pct.tolist() == [[25.0, 75.0], [0.0, 0.0]]
    with pytest.raises(ValueError, match='preds must lie'):
        confusion_matrix([0], [3], 3)
    with pytest.raises(ValueError, match='differ in length'):
        confusion_matrix([0, 1], [0], 2)


def test_confusion_figure(tmp_path):
    import cv2
    from lowlight_mm.evaluation.confusion import plot_confusions
    out = str(tmp_path / 'cm.png')
    m = np.array([[5, 0], [1, 3]])
    plot_confusions([m, m.T], ['sit down', 'stand up'], out, ['A', 'B'])
    img = cv2.imread(out)
    assert img is not None and img.shape[1] > img.shape[0]  # two panels side by side
    with pytest.raises(ValueError, match='for 3 class names'):
        plot_confusions([m], ['a', 'b', 'c'], out)
