"""lowlight_mm.utils.json_files: one checked error per cause, and the lenient read."""
import pytest

from lowlight_mm.utils.cli import InputError
from lowlight_mm.utils.json_files import JSONFileError, read_json, read_json_or_none


class OwnError(InputError):
    pass


def test_a_good_file_is_parsed(tmp_path):
    p = tmp_path / 'a.json'
    p.write_text('{"x": [1, 2.5, null], "y": "\u00e9"}', encoding='utf-8')
    assert read_json(str(p)) == {'x': [1, 2.5, None], 'y': '\u00e9'}
    assert read_json_or_none(str(p), dict) == {'x': [1, 2.5, None], 'y': '\u00e9'}


@pytest.mark.parametrize('content, cause', [
    (None, 'no such file'),
    (b'', 'not valid JSON (the file is empty'),
    (b'  \n', 'not valid JSON (the file is empty'),
    (b'{"x": ', 'not valid JSON (Expecting value: line 1 column 7'),
    (b'\xff\xfe{}', 'not valid JSON ('),
])
def test_each_cause_is_one_error_naming_the_file(tmp_path, content, cause):
    p = tmp_path / 'b.json'
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(JSONFileError) as e:
        read_json(str(p))
    assert str(e.value).startswith(f'{p}: {cause}')
    assert e.value.path == str(p) and str(e.value) == f'{p}: {e.value.cause}'
    assert isinstance(e.value, InputError)
    assert read_json_or_none(str(p)) is None


def test_the_callers_error_and_missing_cause(tmp_path):
    with pytest.raises(OwnError, match=r'm\.json: no such metrics file$'):
        read_json(str(tmp_path / 'm.json'), OwnError, missing='no such metrics file')
    with pytest.raises(OwnError, match='cannot read'):
        read_json(str(tmp_path), OwnError)  # a directory


@pytest.mark.parametrize('content', [b'', b'{"x": ', b'\xff\xfe{}'])
def test_the_callers_invalid_cause(tmp_path, content):
    p = tmp_path / 'c.json'
    p.write_bytes(content)
    with pytest.raises(JSONFileError) as e:
        read_json(str(p), invalid='malformed JSON')
    assert e.value.cause.startswith('malformed JSON (') and 'not valid JSON' not in str(e.value)


def test_the_lenient_read_checks_the_type(tmp_path):
    p = tmp_path / 'd.json'
    p.write_text('[1]')
    assert read_json_or_none(str(p)) == [1]
    assert read_json_or_none(str(p), dict) is None
