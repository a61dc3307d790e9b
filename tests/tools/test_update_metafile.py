"""tools/misc/update_metafile.py: the CLI, and the whole path train -> test -> publish -> metafile -> table."""
import hashlib
import json
import os.path as osp
import shutil

import pytest
import yaml

from helpers import ROOT, half_width_options, load_tool, toy_cfg_options

TOY_CFG = 'configs/pose/td-hm_res18_toy-128x96.py'


def _repo(tmp_path, models=()):
    """A repository skeleton: the toy config, a pose metafile, model-index.yml, a README."""
    root = tmp_path / 'repo'
    (root / 'configs' / 'pose').mkdir(parents=True)
    (root / 'docs').mkdir()
    shutil.copy(osp.join(ROOT, TOY_CFG), root / TOY_CFG)
    colls = yaml.safe_load(open(osp.join(ROOT, 'configs/pose/metafile.yml')))['Collections']
    (root / 'configs/pose/metafile.yml').write_text(
        yaml.safe_dump({'Collections': colls, 'Models': list(models)}))
    (root / 'model-index.yml').write_text('Import:\n- configs/pose/metafile.yml\n')
    (root / 'README.md').write_text('# x\n\n## Model zoo\n\n<!-- model-zoo:start -->\nold\n'
                                    '<!-- model-zoo:end -->\n\nafter\n')
    return root


def _render_args(root):
    return ['--index', str(root / 'model-index.yml'), '--readme', str(root / 'README.md'),
            '--zoo-doc', str(root / 'docs' / 'model_zoo.md')]


def test_render_check_reports_stale_files_and_render_fixes_them(tmp_path, capsys):
    tool = load_tool('misc/update_metafile.py')
    root = _repo(tmp_path, [{'Name': 'm', 'Config': TOY_CFG, 'In Collection': 'SimpleBaseline2D',
                             'Metadata': {'Training Data': 'toy'}}])
    assert tool.main(['--render', '--check', *_render_args(root)]) == 1
    assert 'stale' in capsys.readouterr().err
    assert not (root / 'docs' / 'model_zoo.md').exists()  # --check writes nothing
    assert tool.main(['--render', *_render_args(root)]) == 0
    readme = (root / 'README.md').read_text()
    assert readme.startswith('# x\n\n## Model zoo\n\n<!-- model-zoo:start -->\n')
    assert readme.endswith('<!-- model-zoo:end -->\n\nafter\n') and '\nold\n' not in readme
    assert '| [m](configs/pose/td-hm_res18_toy-128x96.py) | toy | not trained here |' in readme
    assert tool.main(['--render', '--check', *_render_args(root)]) == 0


def test_bad_command_lines(tmp_path, capsys):
    tool = load_tool('misc/update_metafile.py')
    with pytest.raises(SystemExit) as e:
        tool.main([])
    assert e.value.code == 2
    root = _repo(tmp_path)
    meta = str(root / 'configs/pose/metafile.yml')
    assert tool.main([meta, '--config', str(root / TOY_CFG), '--paper-results', '{"a"']) == 2
    assert '--paper-results: not JSON' in capsys.readouterr().err
    assert tool.main([meta, '--config', str(root / TOY_CFG), '--paper-results', '[1]']) == 2
    assert tool.main([meta, '--config', str(root / TOY_CFG), '--metrics',
                      str(tmp_path / 'none.json'), '--no-flops']) == 2
    assert 'no such metrics file' in capsys.readouterr().err
    assert yaml.safe_load(open(meta))['Models'] == []  # nothing half-written


@pytest.mark.slow
def test_train_test_publish_update_render(toy_world, tmp_path, capsys):
    """The worked example on the toy world: what make demo's model goes through."""
    train, test = load_tool('train.py'), load_tool('test.py')
    publish = load_tool('model_converters/publish_model.py')
    update = load_tool('misc/update_metafile.py')
    root = _repo(tmp_path)
    cfg, work = str(root / TOY_CFG), tmp_path / 'work'
    # Half width: the subject is the path from training to the table, not the model.
    opts = toy_cfg_options(toy_world) + half_width_options()
    assert train.main([cfg, '--work-dir', str(work), '--no-validate', '--cfg-options',
                       'train_cfg.max_epochs=1', *opts]) == 0
    raw = work / 'epoch_1.pth'
    assert test.main([cfg, str(raw), '--work-dir', str(work), '--out',
                      str(tmp_path / 'raw.json'), '--cfg-options', *opts]) == 0
    capsys.readouterr()
    assert publish.main([str(raw), str(root / 'work_dirs' / 'zoo' / 'td-hm_res18_toy')]) == 0
    path = capsys.readouterr().out.split('path', 1)[1].split()[0]
    sha = hashlib.sha256(open(path, 'rb').read()).hexdigest()
    # The published file tests to exactly the same metrics as the training checkpoint.
    metrics = tmp_path / 'metrics.json'
    assert test.main([cfg, path, '--work-dir', str(work), '--out', str(metrics),
                      '--cfg-options', *opts]) == 0
    got, before = json.load(open(metrics)), json.load(open(tmp_path / 'raw.json'))
    assert {k: v for k, v in got.items() if k != 'meta'} == \
        {k: v for k, v in before.items() if k != 'meta'}
    assert got['meta']['checkpoint'] == path and got['meta']['sha256'] == sha

    meta = str(root / 'configs/pose/metafile.yml')
    assert update.main([meta, '--config', cfg, '--name', 'td-hm_res18_toy-128x96',
                        '--metrics', str(metrics), '--dataset', 'coco=Toy world val',
                        '--checkpoint', path, '--collection', 'SimpleBaseline2D', '--training-data', 'Toy world train (toy-world)',
                        '--render', *_render_args(root)]) == 0
    entry = yaml.safe_load(open(meta))['Models'][0]
    assert entry['Weights SHA256'] == sha and entry['Metadata']['Epochs'] == 1
    assert entry['Results'][0]['Metrics']['AP'] == round(got['coco/AP'], 4)
    readme = (root / 'README.md').read_text()
    row = next(ln for ln in readme.splitlines() if ln.startswith('| [td-hm_res18_toy'))
    assert f'Toy world val: AP {round(got["coco/AP"], 4)} |' in row
    assert f'sha256 `{sha[:16]}…`' in row and 'Toy world train (toy-world)' in row
    assert update.main(['--render', '--check', *_render_args(root)]) == 0
