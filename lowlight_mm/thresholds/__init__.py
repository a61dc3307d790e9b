"""Keypoint-confidence thresholds: Otsu, Gaussian mixture and Weibull mixture.

Pure numpy/scipy: no torch, no mm* (a test holds it so). Modules, each
importing only those before it: ``common`` (errors, histograms, the Otsu
split), ``mixtures`` (GMM, WMM, the bimodality criterion), ``otsu``, ``api``
(one entry for every method, thresholds files), ``filter`` (dropping
low-score keypoints), ``io`` (score files, read through the bridge), ``figure``
(the score histogram with its thresholds, matplotlib when drawing; imported on
use). The entry is :func:`fit_threshold`::

    from lowlight_mm.thresholds import fit_threshold, load_keypoint_scores
    scores = load_keypoint_scores(['ann.pkl', 'alphapose-results.json'])
    result = fit_threshold(scores.scores, 'otsu')   # ThresholdResult
    result.threshold, result.bimodal
"""
from .api import (METHODS, THRESHOLDS_FORMAT, fit_methods, fit_threshold, load_threshold,
                  load_thresholds, results_table, save_thresholds)
from .common import (DEFAULT_BINS, DegenerateDistributionError, EmptyScoresError,
                     Histogram, NonFiniteScoresError, ThresholdError, ThresholdResult,
                     histogram, prepare_scores)
from .filter import (FILTER_MODES, ThresholdSpec, clip_threshold, filter_keypoints,
                     filter_pose_instances, threshold_spec)
from .io import KeypointScores, ScoreInputError, ScoreSource, load_keypoint_scores
from .mixtures import bimodality, component_pdfs, fit_gmm, fit_wmm
from .otsu import fit_otsu, otsu_split

__all__ = [
    'METHODS', 'THRESHOLDS_FORMAT', 'fit_threshold', 'fit_methods', 'results_table',
    'load_threshold', 'load_thresholds', 'save_thresholds', 'DEFAULT_BINS', 'DegenerateDistributionError', 'EmptyScoresError',
    'Histogram', 'NonFiniteScoresError', 'ThresholdError', 'ThresholdResult', 'histogram',
    'prepare_scores', 'KeypointScores', 'ScoreInputError', 'ScoreSource',
    'load_keypoint_scores', 'bimodality', 'component_pdfs', 'fit_gmm', 'fit_wmm',
    'fit_otsu', 'otsu_split', 'FILTER_MODES', 'ThresholdSpec', 'clip_threshold',
    'filter_keypoints', 'filter_pose_instances', 'threshold_spec'
]
