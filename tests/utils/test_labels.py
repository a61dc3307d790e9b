"""The one --labels format (lowlight_mm.utils.labels): JSON, text and CSV, one parser."""
import json

import pytest

from lowlight_mm.utils.cli import InputError
from lowlight_mm.utils.labels import (LabelEntry, LabelsInputError, label_of,
                                      read_label_table, read_labels)


# Moved from tests/apis/test_extract.py with the parser (it raised ExtractInputError there).
def test_labels_json_and_text(tmp_path):
    j = tmp_path / 'l.json'
    j.write_text(json.dumps({'a': 1, 'sub/b': 4}))
    assert read_labels(str(j)) == {'a': 1, 'sub/b': 4}
    t = tmp_path / 'l.txt'
    t.write_text('video,label\n# c\na 1\nsub/b,4\n')
    assert read_labels(str(t)) == {'a': 1, 'sub/b': 4}
    t.write_text('a 1\nb two\n')
    with pytest.raises(LabelsInputError, match='line 2'):
        read_labels(str(t))
    j.write_text(json.dumps({'a': 'drink'}))
    with pytest.raises(LabelsInputError, match="video 'a': expected an int"):
        read_labels(str(j))


def test_the_csv_columns_of_alphapose_to_mmaction(tmp_path):
    # frame_dir,label[,total_frames[,height,width]], a header row allowed
    t = tmp_path / 'labels.csv'
    t.write_text('frame_dir,label,total_frames,height,width\n'
                 'a,1,20,480,640\n'
                 'b,2,13\n'
                 'c,3\n')
    assert read_label_table(str(t)) == {
        'a': LabelEntry(1, 20, (480, 640)),
        'b': LabelEntry(2, 13, None),
        'c': LabelEntry(3, None, None)}


def test_one_file_mixes_the_separators_and_quotes(tmp_path):
    t = tmp_path / 'labels.txt'
    # a comment before the header, white space, a comma with spaces, a quoted id with a
    # comma in it, Windows separators, and a video named twice (the last line wins)
    t.write_text('# made by hand\n'
                 'video label\n'
                 '\n'
                 'Drink\\Drink_1_1   0\n'
                 'Jump/Jump_1_2 , 1\n'
                 '"clip, take 2",4,9\n'
                 'x 5\n'
                 'x 6\n')
    assert read_labels(str(t)) == {'Drink/Drink_1_1': 0, 'Jump/Jump_1_2': 1,
                                   'clip, take 2': 4, 'x': 6}
    assert read_label_table(str(t))['clip, take 2'] == LabelEntry(4, 9)


@pytest.mark.parametrize('text, where', [
    ('a,1\nb\n', 'line 2'),                 # one field
    ('a,1\nb,1,2,3\n', 'line 2'),           # four fields: neither 2, 3 nor 5
    ('a,1\nb,1,x\n', 'line 2'),             # a frame count that is not an integer
    ('a\n', 'line 1'),                      # a one-field first line is no header
    ('frame_dir,label\n', 'no labels in it'),
    ('# only a comment\n\n', 'no labels in it'),
])
def test_bad_text_names_the_file_and_line(tmp_path, text, where):
    t = tmp_path / 'labels.csv'
    t.write_text(text)
    with pytest.raises(LabelsInputError, match=where) as e:
        read_label_table(str(t))
    assert str(t) in str(e.value) and isinstance(e.value, InputError)


def test_bad_json_and_unreadable_files(tmp_path):
    j = tmp_path / 'l.json'
    for text, msg in (('[1, 2]', 'expected an object'), ('{"a": 1', 'malformed JSON'),
                      ('{"a": true}', "video 'a': expected an int"), ('{}', 'no labels')):
        j.write_text(text)
        with pytest.raises(LabelsInputError, match=msg):
            read_labels(str(j))
    with pytest.raises(LabelsInputError, match='cannot read'):
        read_labels(str(tmp_path / 'missing.txt'))
    with pytest.raises(LabelsInputError, match=r'--labels .*missing\.json: cannot read'):
        read_labels(str(tmp_path / 'missing.json'))
    j.write_text('')
    with pytest.raises(LabelsInputError, match='l.json: malformed JSON'):
        read_labels(str(j))
    b = tmp_path / 'latin1.txt'
    b.write_bytes(b'caf\xe9 1\n')
    with pytest.raises(LabelsInputError, match='cannot read'):
        read_labels(str(b))


def test_label_of_finds_a_video_by_id_or_unique_base_name():
    labels = {'Drink/Drink_1_1': 0, 'Jump_1_2': 1, 'A/x': 2, 'B/x': 3}
    assert label_of(labels, 'Drink/Drink_1_1') == 0
    assert label_of(labels, 'Drink_1_1') == 0            # the id's base name, unique
    assert label_of(labels, 'Jump/Jump_1_2') == 1        # the table names the base
    assert label_of(labels, 'C/x') is None               # two videos are named x
    assert label_of(labels, 'nope') is None
