"""Every tool reports bad input the same way (lowlight_mm.utils.cli).

A missing input file (or, for the generators, which read none, an invalid
count) gives exit code 2 and exactly one stderr line,
``<tool>: error: <cause>``, the cause naming the file. Not covered:
train/test (tests/tools/test_train_test.py checks them), the dist/slurm
shell scripts, the demo and check_env.py (it reads no input).
"""
import os
import os.path as osp
import subprocess
import sys

import pytest

from helpers import ROOT, load_tool
from lowlight_mm.utils.cli import EXIT_BAD_INPUT

MISSING = 'no_such_input.json'


def _cases(tmp):
    miss = osp.join(tmp, MISSING)
    out = osp.join(tmp, 'out')
    return {
        'analysis/compare_pipelines.py': [miss, miss, '--out-dir', out],
        'analysis/fit_threshold.py': [miss],
        'analysis/image_stats.py': [miss, '--out', out + '.json'],
        'analysis/score_histogram.py': [miss, '--out', out + '.png'],
        'analysis/show_night_pairs.py': ['--ann', miss, '--img-dir', tmp, '--out',
                                         out + '.png'],
        'analysis/threshold_sweep.py': ['--model', 'M', miss, miss, '--config', miss,
                                        '--checkpoint', miss, '--out-dir', out],
        'dataset_converters/arid_to_mmaction.py': ['--results', tmp, '--split-list', miss,
                                                   '--out', out + '.pkl'],
        'dataset_converters/alphapose_to_mmaction.py': [
            '--results', miss, '--label', '0', '--img-shape', '2', '2', '--out',
            out + '.pkl'],
        'dataset_converters/coco_to_night.py': [
            '--ann', miss, '--img-dir', tmp, '--out-img-dir', out,
            '--out-ann', out + '.json', '--no-progress'],
        'model_converters/alphapose_to_mmpose.py': [miss, out + '.pth'],
        'model_converters/publish_model.py': [miss, out],
        'analysis/leaderboard.py': [miss, '--out', out + '.md'],
        'analysis/pose_ap_bootstrap.py': [miss, miss, '--ann', miss, '--out', out + '.json'],
        'demo/demo_spread.py': [miss, '--out', out + '.md'],
        'dataset_converters/extract_poses.py': [miss, '--boxes', miss, '--pose-config', miss,
                                                '--pose-checkpoint', miss, '--out',
                                                out + '.pkl'],
        'deployment/export_onnx.py': ['pose', miss, miss, out + '.onnx'],
        'misc/repro_fingerprint.py': ['--config', miss, '--out', out + '.json'],
        'ros2/social_node.py': ['--params-file', miss],
        'misc/update_metafile.py': [out + '.yml', '--config', osp.join(ROOT, 'configs', 'pose',
                                    'td-hm_res18_toy-128x96.py'), '--metrics', miss],
        # No input file: an impossible count is their bad input.
        'dataset_converters/make_toy_coco.py': ['--out', out, '--num-train', '0'],
        'dataset_converters/make_toy_actions.py': ['--out', out + '.pkl', '--num-val', '0'],
        'dataset_converters/make_toy_videos.py': ['--out', out, '--frames', '0'],
    }


TOOLS = sorted(_cases('/x'))


def test_every_tool_is_listed():
    """A new tool under tools/ must join the list (or the exclusions above)."""
    import glob
    found = {osp.relpath(p, osp.join(ROOT, 'tools'))
             for p in glob.glob(osp.join(ROOT, 'tools', '*', '*.py'))}
    excluded = {'demo/run_demo.py'}
    # The demo's own code (run_demo, its report modules, video_actions), but
    # not its listed tools.
    excluded |= {p for p in found if p.startswith('demo/')} - set(TOOLS)
    assert found - excluded == set(TOOLS)


@pytest.mark.parametrize('tool', TOOLS)
def test_bad_input_exits_2_with_one_error_line(tool, tmp_path, capsys):
    mod = load_tool(tool)
    argv = _cases(str(tmp_path))[tool]
    capsys.readouterr()
    assert mod.main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    name = osp.splitext(osp.basename(tool))[0]
    assert len(err) == 1, err
    assert err[0].startswith(f'{name}: error: '), err[0]
    if MISSING in ' '.join(argv):
        assert MISSING in err[0]
    assert not any(n.startswith('out') for n in os.listdir(tmp_path))  # nothing written


def test_the_process_exit_code_is_2():
    """The code main() returns is the process's (sys.exit(main()))."""
    res = subprocess.run([sys.executable, osp.join(ROOT, 'tools', 'analysis', 'fit_threshold.py'),
                          MISSING], capture_output=True, text=True, cwd=ROOT,
                         env=dict(os.environ, PYTHONPATH=ROOT))
    assert res.returncode == EXIT_BAD_INPUT
    assert res.stderr.strip().splitlines() == [
        f'fit_threshold: error: {MISSING}: no such file or folder']
