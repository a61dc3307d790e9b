"""The MMAction2 skeleton annotation writer, and the round trip through it."""
import os
import pickle
from functools import partial

import numpy as np
import pytest

from lowlight_mm.bridge import Detections, read_alphapose, read_mmpose, read_poses
from lowlight_mm.bridge.skeleton import (ConversionStats, VideoJob, build_annotation,
                                         convert_videos, load_annotations, scale_to_short_side,
                                         write_annotations)
from lowlight_mm.testing.poses import (alphapose_records, dump_json, mmpose_dump_samples,
                                       mmpose_video_json, openpose_dict,
                                       pose_inference_results, synthetic_tracks)
from lowlight_mm.thresholds import filter_keypoints

IMG = (240, 320)


def _expected(kp, sc, pr, factor=1.0):
    """The (M, T, 17, ...) arrays a perfect conversion gives: missing frames zero,
    persons ranked by summed keypoint score."""
    kp17 = np.where(pr[..., None, None], kp[:, :, :17], 0) * np.float32(factor)
    sc17 = np.where(pr[..., None], sc[:, :, :17], 0)
    order = np.argsort(-sc17.sum((1, 2)), kind='stable')
    return kp17[order].astype(np.float32), sc17[order]


def _write_layout(tmp_path, kind, kp, sc, pr, tracked):
    p = str(tmp_path / f'{kind}.json')
    if kind in ('cmu', 'open'):
        dump_json(openpose_dict(kp, sc, pr, kind), p)
    else:
        recs = alphapose_records(kp, sc, pr, tracked=tracked)
        order = np.random.default_rng(1).permutation(len(recs))
        dump_json([recs[i] for i in order], p)
    return p


@pytest.mark.parametrize('kind,k', [('coco17', 17), ('halpe26', 26), ('halpe136', 136),
                                    ('coco_wholebody133', 133), ('cmu', 17), ('open', 17)])
@pytest.mark.parametrize('tracked', [True, False])
def test_round_trip_with_short_side(tmp_path, kind, k, tracked):
    kp, sc, pr = synthetic_tracks(30, 2, IMG, num_keypoints=k, missing=0.15, seed=k)
    p = _write_layout(tmp_path, kind, kp, sc, pr, tracked)
    ann, stats = build_annotation(read_alphapose(p), 'clip', 4, IMG, total_frames=30,
                                  short_side=480)
    ekp, esc = _expected(kp, sc, pr, 2.0)
    assert ann['keypoint'].dtype == ann['keypoint_score'].dtype == np.float32
    assert ann['keypoint'].shape == (2, 30, 17, 2)
    np.testing.assert_allclose(ann['keypoint'], ekp, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(ann['keypoint_score'], esc, rtol=1e-6)
    assert ann['img_shape'] == (480, 640) and ann['original_shape'] == IMG
    assert ann['total_frames'] == 30 and ann['label'] == 4 and ann['frame_dir'] == 'clip'
    assert stats.persons == 2 and stats.records == int(pr.sum()) and stats.duplicates == 0


@pytest.mark.parametrize('source', ['json', 'dump', 'pose_inference'])
def test_round_trip_mmpose(tmp_path, source):
    kp, sc, pr = synthetic_tracks(20, 2, IMG, missing=0.1, seed=5)
    if source == 'json':
        p = str(tmp_path / 'v.json')
        dump_json(mmpose_video_json(kp, sc, pr), p)
        det = read_poses(p)
    elif source == 'dump':
        p = str(tmp_path / 'v.pkl')
        with open(p, 'wb') as f:
            pickle.dump(mmpose_dump_samples(kp, sc, pr), f)
        det = read_poses(p)
    else:
        det = read_mmpose(pose_inference_results(kp, sc, pr))
    ann, _ = build_annotation(det, 'v', 0, IMG, total_frames=20)
    ekp, esc = _expected(kp, sc, pr)
    np.testing.assert_allclose(ann['keypoint'], ekp, rtol=1e-6)
    np.testing.assert_allclose(ann['keypoint_score'], esc, rtol=1e-6)


def test_scale_to_short_side():
    assert scale_to_short_side((240, 320), None) == ((240, 320), 1.0)
    assert scale_to_short_side((1080, 1920), 480) == ((480, 853), 480 / 1080)
    assert scale_to_short_side((640, 360), 256) == ((455, 256), 256 / 360)
    with pytest.raises(ValueError, match='positive'):
        scale_to_short_side((0, 10), 5)


def test_frames_without_detection_and_total_frames(tmp_path):
    kp, sc, pr = synthetic_tracks(10, 1, IMG, seed=0)
    pr[0, 3:5] = False
    pr[0, 9] = False
    det = read_alphapose(_write_layout(tmp_path, 'coco17', kp, sc, pr, True))
    ann, _ = build_annotation(det, 'v', 0, IMG)
    assert ann['total_frames'] == 9  # last index + 1 when unknown
    assert (ann['keypoint_score'][0, 3:5] == 0).all() and (ann['keypoint'][0, 3:5] == 0).all()
    ann, stats = build_annotation(det, 'v', 0, IMG, total_frames=12)
    assert ann['keypoint'].shape == (1, 12, 17, 2) and stats.frames == 12
    ann, stats = build_annotation(det, 'v', 0, IMG, total_frames=6)
    assert ann['keypoint'].shape == (1, 6, 17, 2) and stats.out_of_range == 3


def test_keep_the_m_best_tracks_in_rank_order(tmp_path):
    kp, sc, pr = synthetic_tracks(15, 3, IMG, seed=7)  # person scores fall with p
    p = _write_layout(tmp_path, 'coco17', kp, sc, pr, True)
    ann, stats = build_annotation(read_alphapose(p), 'v', 0, IMG, num_person=2)
    ekp, _ = _expected(kp, sc, pr)
    np.testing.assert_allclose(ann['keypoint'], ekp[:2], rtol=1e-6)
    assert stats.tracks == 3 and stats.persons == 2 and stats.dropped_records == 15
    # the weakest person made the strongest: it comes first
    sc2 = sc.copy()
    sc2[2] = 1.0
    p = _write_layout(tmp_path, 'coco17', kp, sc2, pr, True)
    ann, _ = build_annotation(read_alphapose(p), 'v', 0, IMG, num_person=1)
    np.testing.assert_allclose(ann['keypoint'][0], kp[2], rtol=1e-6)


def test_duplicates_keep_the_highest_score(tmp_path):
    kp, sc, pr = synthetic_tracks(5, 1, IMG, seed=8)
    recs = alphapose_records(kp, sc, pr)
    dup = dict(recs[2])
    dup['keypoints'] = [v * 0.5 if i % 3 == 2 else v + 7 for i, v in enumerate(dup['keypoints'])]
    recs.insert(0, dup)  # a weaker copy of (frame 2, idx 0), first in the file
    p = str(tmp_path / 'd.json')
    dump_json(recs, p)
    ann, stats = build_annotation(read_alphapose(p), 'v', 0, IMG)
    assert stats.duplicates == 1
    np.testing.assert_allclose(ann['keypoint'][0, 2], kp[0, 2], rtol=1e-6)


def test_untracked_input_uses_the_tracker(tmp_path):
    kp, sc, pr = synthetic_tracks(40, 2, IMG, crossing=True, seed=2)
    p = _write_layout(tmp_path, 'coco17', kp, sc, pr, tracked=False)
    det = read_alphapose(p)
    assert not det.has_track_ids
    ann, stats = build_annotation(det, 'v', 0, IMG)
    assert stats.tracks == 2
    np.testing.assert_allclose(ann['keypoint'], kp, rtol=1e-6)


def test_empty_video():
    ann, stats = build_annotation(Detections.empty(), 'v', 1, IMG)
    assert ann['keypoint'].shape == (0, 1, 17, 2) and ann['total_frames'] == 1
    assert stats.empty_videos == 1 and stats.persons == 0
    ann, _ = build_annotation(Detections.empty('halpe26'), 'v', 1, IMG, total_frames=30)
    assert ann['keypoint'].shape == (0, 30, 17, 2)


def test_bad_arguments():
    with pytest.raises(ValueError, match=r'v: img_shape \(h, w\).*required'):
        build_annotation(Detections.empty(), 'v', 0, None)
    with pytest.raises(ValueError, match='num_person'):
        build_annotation(Detections.empty(), 'v', 0, IMG, num_person=0)


def test_conversion_time_score_filter(tmp_path):
    kp, sc, pr = synthetic_tracks(10, 2, IMG, seed=9)
    det = read_alphapose(_write_layout(tmp_path, 'coco17', kp, sc, pr, True))
    thr = 0.8
    ann, stats = build_annotation(det, 'v', 0, IMG,
                                  keypoint_filter=partial(filter_keypoints, threshold=thr))
    low = sc < thr
    assert stats.filtered_keypoints == int(low.sum()) > 0
    assert (ann['keypoint_score'][low] == 0).all() and (ann['keypoint'][low] == 0).all()
    np.testing.assert_allclose(ann['keypoint'][~low], kp[~low], rtol=1e-6)


def test_write_annotations_atomic(tmp_path):
    out = str(tmp_path / 'sub' / 'ann.pkl')
    a = dict(frame_dir='a', label=0, keypoint=np.zeros((1, 2, 17, 2), np.float32))
    write_annotations([a], out, {'test': ['a']})
    data = load_annotations(out)
    assert data['split'] == {'test': ['a']} and data['annotations'][0]['frame_dir'] == 'a'
    assert os.listdir(tmp_path / 'sub') == ['ann.pkl']
    with pytest.raises(Exception):
        write_annotations([dict(frame_dir='b', bad=lambda: 0)], out)  # not picklable
    assert os.listdir(tmp_path / 'sub') == ['ann.pkl']  # no temp file left behind
    assert load_annotations(out)['annotations'][0]['frame_dir'] == 'a'  # old file kept
    assert write_annotations([a], out)['split'] == {'all': ['a']}


def test_convert_videos_reports_bad_files_and_goes_on(tmp_path):
    kp, sc, pr = synthetic_tracks(8, 2, IMG, seed=4)
    good = _write_layout(tmp_path, 'coco17', kp, sc, pr, True)
    bad = tmp_path / 'bad.json'
    bad.write_text('[{"image_id": "0.jpg", "keypoints": [1, 2')
    empty = tmp_path / 'empty.json'
    empty.write_text('[]')
    jobs = [VideoJob(good, 'good', 1, IMG), VideoJob(str(bad), 'bad', 1, IMG),
            VideoJob(str(tmp_path / 'missing.json'), 'missing', 1, IMG),
            VideoJob(str(empty), 'empty', 1, IMG)]
    anns, stats, errors = convert_videos(jobs, progress=False)
    assert [a['frame_dir'] for a in anns] == ['good', 'empty']
    assert stats.failed == 2 and stats.empty_videos == 1 and stats.videos == 2
    assert stats.empty_names == ['empty'] and 'empty_names' not in stats.summary()
    assert len(errors) == 2 and 'bad.json: record 0' in errors[0]
    assert 'missing.json: cannot read' in errors[1]
    anns, stats, _ = convert_videos(jobs, progress=False, drop_empty=True)
    assert [a['frame_dir'] for a in anns] == ['good']
    assert stats.dropped_empty == 1 and stats.empty_videos == 1


def test_convert_videos_workers_agree(tmp_path):
    jobs = []
    for v in range(4):
        kp, sc, pr = synthetic_tracks(6, 2, IMG, missing=0.2, seed=v)
        p = str(tmp_path / f'{v}.json')
        dump_json(alphapose_records(kp, sc, pr, tracked=False), p)
        jobs.append(VideoJob(p, str(v), v, IMG))
    one, s1, _ = convert_videos(jobs, workers=1, progress=False)
    two, s2, _ = convert_videos(jobs, workers=2, progress=False)
    assert s1 == s2
    for a, b in zip(one, two):
        assert a['frame_dir'] == b['frame_dir']
        np.testing.assert_array_equal(a['keypoint'], b['keypoint'])


def test_stats_add_up():
    s = ConversionStats(videos=1, records=5)
    s += ConversionStats(videos=2, duplicates=1)
    assert (s.videos, s.records, s.duplicates) == (3, 5, 1)
    assert 'videos=3' in s.summary() and 'duplicates=1' in s.summary()


@pytest.mark.slow
def test_output_runs_through_posedataset_and_the_stgcn_test_pipeline(tmp_path):
    from mmaction.datasets import PoseDataset
    from mmengine.registry import init_default_scope

    import lowlight_mm  # noqa: F401  (compat before mmaction)
    init_default_scope('mmaction')

    kp, sc, pr = synthetic_tracks(37, 2, IMG, num_keypoints=26, missing=0.1, seed=11)
    p = _write_layout(tmp_path, 'halpe26', kp, sc, pr, False)
    a1, _ = build_annotation(read_alphapose(p), 'x/one', 2, IMG, short_side=480)
    a2, _ = build_annotation(Detections.empty(), 'x/two', 5, IMG, total_frames=20)
    out = str(tmp_path / 'ann.pkl')
    write_annotations([a1, a2], out, {'test1': ['x/one', 'x/two'], 'other': []})
    # mmaction2's stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py test_pipeline
    pipeline = [dict(type='PreNormalize2D'), dict(type='GenSkeFeat', dataset='coco', feats=['j']),
                dict(type='UniformSampleFrames', clip_len=100, num_clips=10, test_mode=True),
                dict(type='PoseDecode'), dict(type='FormatGCNInput', num_person=2),
                dict(type='PackActionInputs')]
    ds = PoseDataset(ann_file=out, pipeline=pipeline, split='test1', test_mode=True)
    assert len(ds) == 2
    one, two = ds[0], ds[1]
    assert tuple(one['inputs'].shape) == (10, 2, 100, 17, 3)
    assert tuple(two['inputs'].shape) == (10, 2, 100, 17, 3)
    assert one['data_samples'].gt_label.item() == 2 and two['data_samples'].gt_label.item() == 5
    x = one['inputs'].numpy()
    # PreNormalize2D used img_shape (480, 640): detected joints land in [-1, 1]
    vis = x[..., 2] > 0
    assert vis.any() and np.abs(x[..., :2][vis]).max() <= 1.0
    assert float(np.abs(two['inputs'].numpy()).max()) == 0.0  # zero persons, zero-padded
