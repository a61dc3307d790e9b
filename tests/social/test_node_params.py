"""social/node_params.py: the social node's parameter table and its ROS 2 parameters YAML."""
import argparse

import pytest
import yaml

from lowlight_mm.social.node_params import (NODE_NAME, PARAMS, check_param, node_settings,
                                            parse_bool, read_params)
from lowlight_mm.utils.cli import CLIError


def _write(tmp_path, doc):
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def test_node_entry_merges_over_the_wildcard_as_rclcpp_does(tmp_path):
    """'/**' applies to every node; the node's own entry (namespaced or not) comes last;
    another node's entry is not read."""
    path = _write(tmp_path, {
        '/robot/social_node': {'ros__parameters': {'window': 16, 'camera_height': 1}},
        '/**': {'ros__parameters': {'window': 32, 'publish': True, 'grid_topic': '/g'}},
        'other_node': {'ros__parameters': {'window': 64}}})
    # camera_height is a float: the int 1 is read as 1.0
    assert read_params(path) == {'window': 16, 'publish': True, 'grid_topic': '/g',
                                 'camera_height': 1.0}
    assert isinstance(read_params(path)['camera_height'], float)
    assert read_params(path, 'other_node')['window'] == 64


def test_settings_are_defaults_then_file_then_flags(tmp_path):
    path = _write(tmp_path, {NODE_NAME: {'ros__parameters': {'window': 16, 'stride': 2}}})
    args = node_settings(path, NODE_NAME, {'stride': 4, 'smoothing': None})
    assert (args.window, args.stride, args.smoothing) == (16, 4, PARAMS['smoothing'][1])
    assert set(vars(args)) == set(PARAMS)
    assert node_settings(None, NODE_NAME, {}).grid == [0.0, -4.0, 8.0, 8.0, 0.05]


@pytest.mark.parametrize('name,value,match', [
    ('window', 2.5, 'window: expected int, got 2.5'),
    ('publish', 1, 'publish: expected bool, got 1'),
    ('window', True, 'window: expected int, got True'),
    ('grid', [0, 0, 8, 8], r'grid: expected floats:5, got \[0, 0, 8, 8\]'),
    ('nope', 1, "unknown parameter 'nope'")])
def test_a_wrong_type_or_an_unknown_name_is_one_line_naming_it(name, value, match):
    with pytest.raises(CLIError, match=f'^--params-file f.yaml: {match}'):
        check_param('f.yaml', name, value)


def test_file_errors(tmp_path):
    with pytest.raises(CLIError, match="no entry for node 'social_node'"):
        read_params(_write(tmp_path, {'other': {'ros__parameters': {}}}))
    with pytest.raises(CLIError, match='expected social_node: ros__parameters:'):
        read_params(_write(tmp_path, {'social_node': {'window': 3}}))
    with pytest.raises(CLIError, match='expected a mapping of node names, got list'):
        read_params(_write(tmp_path, [1, 2]))
    with pytest.raises(CLIError, match='cannot read'):
        read_params(str(tmp_path / 'none.yaml'))


def test_parse_bool():
    assert [parse_bool(t) for t in ('true', 'On', '1', 'false', 'NO', '0')] == \
        [True, True, True, False, False, False]
    with pytest.raises(argparse.ArgumentTypeError, match="got 'maybe'"):
        parse_bool('maybe')
