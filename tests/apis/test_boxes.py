"""The --boxes JSON reader: both documented forms, and its error messages."""
import json

import numpy as np
import pytest

from lowlight_mm.apis.boxes import BoxesInputError, read_boxes


def _write(tmp_path, obj, name='boxes.json'):
    p = tmp_path / name
    p.write_text(json.dumps(obj))
    return str(p)


RECORDS = [
    {'video': 'clip', 'frame': 0, 'bbox': [10, 20, 30, 40], 'score': 0.6, 'category_id': 1},
    {'video': 'clip', 'frame': 0, 'bbox': [100, 20, 30, 40], 'score': 0.9},
    {'video': 'clip.mp4', 'frame': 2, 'bbox': [1.5, 2.5, 3, 4]},          # score 1, ext dropped
    {'video': 'Drink/Drink_1_1', 'frame': 1, 'bbox': [0, 0, 5, 5], 'score': 0.2},
    {'video': 'clip', 'frame': 1, 'bbox': [0, 0, 9, 9], 'score': 1.0, 'category_id': 3},
]


def test_record_list_to_xyxy_sorted_by_score(tmp_path):
    t = read_boxes(_write(tmp_path, RECORDS))
    assert t.num_records == 4  # the category-3 box is not a person
    # xywh (10, 20, 30, 40) is xyxy (10, 20, 40, 60); the 0.9 box comes first
    np.testing.assert_array_equal(t.boxes("clip", 0), np.float32([[100, 20, 130, 60, 0.9],
                                                                 [10, 20, 40, 60, 0.6]]))
    np.testing.assert_array_equal(t.boxes('clip', 2), [[1.5, 2.5, 4.5, 6.5, 1.0]])
    assert t.boxes('clip', 1).shape == (0, 5)
    assert sorted(t.for_video('clip')) == [0, 2]


def test_score_threshold_and_lookup_by_base_name(tmp_path):
    t = read_boxes(_write(tmp_path, RECORDS), score_thr=0.5)
    assert t.num_kept == 3
    assert t.for_video('Drink/Drink_1_1') == {}          # 0.2 < 0.5
    t = read_boxes(_write(tmp_path, RECORDS))
    # the file says Drink/Drink_1_1; an input whose id is Drink_1_1 finds it, and back
    assert t.key_of('Drink_1_1') == 'Drink/Drink_1_1'
    assert t.key_of('other/clip') == 'clip'
    assert t.key_of('nothing') is None


def test_coco_form_equals_record_form(tmp_path):
    coco = {'images': [{'id': 7, 'video': 'clip', 'frame': 0},
                       {'id': 8, 'file_name': 'clip/img_00003.jpg'},
                       {'id': 9, 'file_name': 'Drink/Drink_1_1/2.jpg'}],
            'annotations': [
                {'image_id': 7, 'bbox': [10, 20, 30, 40], 'score': 0.6, 'category_id': 1},
                {'image_id': 7, 'bbox': [100, 20, 30, 40], 'score': 0.9, 'category_id': 1},
                {'image_id': 8, 'bbox': [1.5, 2.5, 3, 4], 'category_id': 1},
                {'image_id': 9, 'bbox': [0, 0, 5, 5], 'score': 0.2, 'category_id': 1}]}
    a = read_boxes(_write(tmp_path, RECORDS, 'a.json'))
    b = read_boxes(_write(tmp_path, coco, 'b.json'), frame_base=1)  # img_00003 is frame 2
    assert a.videos.keys() == b.videos.keys()
    for v in a.videos:
        assert a.videos[v].keys() == b.videos[v].keys()
        for f in a.videos[v]:
            np.testing.assert_array_equal(a.videos[v][f], b.videos[v][f])
    coco['detections'] = coco.pop('annotations')
    c = read_boxes(_write(tmp_path, coco, 'c.json'), frame_base=1)
    assert c.num_records == b.num_records == 4


@pytest.mark.parametrize('bad, match', [
    ([{'video': 'a', 'frame': 0}], r"record 0, field 'bbox': missing"),
    ([RECORDS[0], {'video': 'a', 'frame': -1, 'bbox': [0, 0, 1, 1]}], r"record 1, field 'frame'"),
    ([{'video': 'a', 'frame': 0, 'bbox': [0, 0, 1]}], r"field 'bbox': expected \[x, y, w, h\]"),
    ([{'video': 'a', 'frame': 0, 'bbox': [0, 0, 0, 5]}], r'width and height must be > 0'),
    ([{'video': 'a', 'frame': 0, 'bbox': [0, 0, 2, 2], 'score': 'hi'}], r"field 'score'"),
    ({'images': [{'id': 1, 'video': 'a', 'frame': 0}],
      'annotations': [{'image_id': 2, 'bbox': [0, 0, 1, 1]}]}, r'image_id 2 is not in the images'),
    ({'images': [{'id': 1, 'file_name': 'a/nonumber.jpg'}], 'annotations': []},
     r'no frame number'),
    ({'annotations': []}, r"field 'images'"),
    ('text', r'expected a list'),
])
def test_errors_name_the_record_and_field(tmp_path, bad, match):
    p = _write(tmp_path, bad)
    with pytest.raises(BoxesInputError, match=match) as e:
        read_boxes(p)
    assert p in str(e.value)


def test_malformed_json_names_the_file(tmp_path):
    p = tmp_path / 'x.json'
    p.write_text('[{"video": ')
    with pytest.raises(BoxesInputError, match='x.json: malformed JSON'):
        read_boxes(str(p))
    p.write_text('')
    with pytest.raises(BoxesInputError, match='x.json: malformed JSON'):
        read_boxes(str(p))
    with pytest.raises(BoxesInputError, match='y.json: cannot read'):
        read_boxes(str(tmp_path / 'y.json'))


def test_missing_names_the_videos_without_boxes_and_refuses_a_file_for_others(tmp_path):
    p = _write(tmp_path, RECORDS)
    t = read_boxes(p)  # videos 'clip' and 'Drink/Drink_1_1'
    # 'Drink_1_1' is found by base name, 'x/clip' by its id's base name
    assert t.missing(['clip', 'Drink_1_1', 'x/clip', 'other', 'Jump/J']) == ['other', 'Jump/J']
    assert t.missing(['clip']) == [] and t.missing([]) == []
    with pytest.raises(BoxesInputError, match=r"names none of the 2 input videos \(first "
                                              r"id: 'a'; the file has \['Drink/Drink_1_1', "
                                              r"'clip'\]\)") as e:
        t.missing(['a', 'b'])
    assert str(e.value).startswith(p)


def test_input_notes_name_videos_without_boxes_and_boxes_without_videos(tmp_path):
    p = _write(tmp_path, RECORDS)
    # 'clip': 3 person boxes (frames 0, 0, 2; the category-3 one is not a person),
    # 'Drink/Drink_1_1': 1
    t = read_boxes(p)
    assert t.unused(['clip']) == {'Drink/Drink_1_1': 1}
    assert t.unused(['x/clip', 'Drink_1_1']) == {}
    assert t.unused(['Drink_1_1']) == {'clip': 3}
    assert t.input_notes(['clip', 'other']) == [
        "note: --boxes names no box of video 'other': it gets no person",
        f"note: --boxes {p}: 1 video id(s) match no input, their 1 box(es) unused: "
        "'Drink/Drink_1_1'"]
    # a shard's inputs: the other shard's video is an input, its boxes are not unused
    assert t.input_notes(['clip'], all_ids=['clip', 'Drink_1_1']) == []
