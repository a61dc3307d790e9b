"""lowlight_mm.evaluation.metafile, .model_facts, .model_zoo: entries from measurements, openmim reading the index, rendering."""
import hashlib
import json
import os.path as osp
import shutil
import subprocess
import sys

import pytest
import torch
import yaml

from helpers import ROOT
from lowlight_mm.evaluation import metafile as mf
from lowlight_mm.evaluation import model_facts as facts
from lowlight_mm.evaluation import model_zoo as zoo
from lowlight_mm.utils.cli import InputError

TOY_CFG = 'configs/pose/td-hm_res18_toy-128x96.py'
COLLECTIONS = {'Collections': [{'Name': 'SimpleBaseline2D', 'README': 'README.md',
                                'Paper': {'Title': 'Simple baselines', 'URL': 'http://x'}}],
               'Models': []}


def test_results_from_metrics_groups_by_prefix():
    got = mf.results_from_metrics(
        {'coco/AP': 0.123456, 'coco/AP .5': 0.5, 'coco-night/AP': 0.1, 'acc/top1': 1},
        'Body 2D Keypoint', {'coco': 'COCO val2017'})
    assert got == [
        {'Task': 'Body 2D Keypoint', 'Dataset': 'COCO val2017',
         'Metrics': {'AP': 0.1235, 'AP .5': 0.5}},
        {'Task': 'Body 2D Keypoint', 'Dataset': 'coco-night', 'Metrics': {'AP': 0.1}},
        {'Task': 'Body 2D Keypoint', 'Dataset': 'acc', 'Metrics': {'top1': 1}}]


@pytest.mark.parametrize('text, match', [
    ('{"coco/AP": ', 'not valid JSON'), ('[1]', 'expected a JSON object'),
    ('{"coco/AP": NaN}', 'expected a finite number'), ('{"coco/AP": "0.5"}', 'finite number'),
    ('{"meta": {}}', 'holds no'),
])
def test_read_metrics_refuses(tmp_path, text, match):
    p = tmp_path / 'm.json'
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        mf.read_metrics(str(p))


def _closed_form_td_hm_res18_params():
    """ResNet-18 without its fc (torchvision's count) + HeatmapHead by hand."""
    import torchvision
    r18 = torchvision.models.resnet18()
    backbone = sum(p.numel() for p in r18.parameters()) - (512 * 1000 + 1000)
    deconv = 512 * 128 * 16 + 2 * 128 + 2 * (128 * 128 * 16 + 2 * 128)  # no bias, BN w+b
    final = 128 * 17 + 17
    return backbone + deconv + final


@pytest.fixture
def zoo_repo(tmp_path):
    """A repository with the toy config, a metafile skeleton and a published checkpoint."""
    from mmengine.config import Config
    from mmpose.apis import init_model

    from lowlight_mm.checkpoint import publish_checkpoint
    root = tmp_path / 'repo'
    (root / 'configs' / 'pose').mkdir(parents=True)
    shutil.copy(osp.join(ROOT, TOY_CFG), root / TOY_CFG)
    (root / 'configs/pose/metafile.yml').write_text(yaml.safe_dump(COLLECTIONS))
    cfg = Config.fromfile(str(root / TOY_CFG))
    trained = Config.fromfile(str(root / TOY_CFG))
    trained.merge_from_dict({'train_cfg.max_epochs': 2, 'train_dataloader.batch_size': 8})
    model = init_model(cfg, None, device='cpu')
    raw = tmp_path / 'epoch_2.pth'
    torch.save({'meta': {'epoch': 2, 'cfg': trained.pretty_text},
                'state_dict': model.state_dict(), 'optimizer': {}}, raw)
    path, sha = publish_checkpoint(str(raw), str(root / 'work_dirs' / 'td-hm'))
    return root, path, sha


def _metrics(path, **values):
    path.write_text(json.dumps({**values, 'meta': {'config': TOY_CFG}}))
    return str(path)


def test_update_model_entry_from_measurements(zoo_repo, tmp_path):
    from torch.utils.flop_counter import FlopCounterMode
    root, ckpt, sha = zoo_repo
    meta = str(root / 'configs/pose/metafile.yml')
    day = _metrics(tmp_path / 'day.json', **{'coco/AP': 0.0812345, 'coco/AP .5': 0.3})
    entry, notes = mf.update_model_entry(meta, 'toy', str(root / TOY_CFG), day, ckpt,
                                         datasets={'coco': 'Toy world val'})
    assert notes == []
    md = entry['Metadata']
    assert md['Parameters'] == _closed_form_td_hm_res18_params() == 12752337
    assert md['Epochs'] == 2 and md['Batch Size'] == 8  # what training ran, not the file's 12/32
    assert md['Architecture'] == ['ResNet', 'HeatmapHead']
    assert md['Training Data'] == 'CocoDataset data/toy_coco/annotations/toy_train.json'
    # FLOPs (multiply-accumulates) against torch's own counter (2 FLOPs per MAC)
    from mmpose.apis import init_model
    with FlopCounterMode(display=False) as fc, torch.no_grad():
        init_model(str(root / TOY_CFG), None, device='cpu')(torch.zeros(1, 3, 128, 96), None)
    assert md['FLOPs Input'] == '1x3x128x96'
    assert abs(md['FLOPs'] / (fc.get_total_flops() / 2) - 1) < 0.01
    assert entry['Weights'] == osp.relpath(ckpt, root)
    assert entry['Weights SHA256'] == sha == hashlib.sha256(open(ckpt, 'rb').read()).hexdigest()
    assert entry['Results'] == [{'Task': 'Body 2D Keypoint', 'Dataset': 'Toy world val',
                                 'Metrics': {'AP': 0.0812, 'AP .5': 0.3}}]
    assert entry['Config'] == TOY_CFG and entry['In Collection'] == 'SimpleBaseline2D'

    # A second dataset adds a Result; re-measuring one replaces it; Paper Results survive.
    on_disk = yaml.safe_load(open(meta))
    on_disk['Models'][0]['Paper Results'] = [{'Task': 'T', 'Dataset': 'P', 'Metrics': {'x': 1}}]
    open(meta, 'w').write(yaml.safe_dump(on_disk))
    night = _metrics(tmp_path / 'night.json', **{'coco-night/AP': 0.05})
    again = _metrics(tmp_path / 'again.json', **{'coco/AP': 0.09})
    entry, _ = mf.update_model_entry(meta, 'toy', str(root / TOY_CFG), [night, again],
                                     datasets={'coco': 'Toy world val'}, flops=False)
    assert [(r['Dataset'], r['Metrics']) for r in entry['Results']] == [
        ('coco-night', {'AP': 0.05}), ('Toy world val', {'AP': 0.09})]
    assert entry['Paper Results'][0]['Dataset'] == 'P' and entry['Weights SHA256'] == sha
    assert 'FLOPs' not in entry['Metadata']
    assert [m['Name'] for m in yaml.safe_load(open(meta))['Models']] == ['toy']


@pytest.mark.parametrize('meta, why', [
    ({'epoch': 2}, "no 'cfg'"),
    ({'epoch': 2, 'cfg': 'model = dict(type=  # a torn config'}, 'cannot be parsed'),
])
def test_a_checkpoint_without_its_training_config_is_an_error(meta, why, tmp_path,
                                                               monkeypatch):
    # The config file may not be what training ran with (overrides, a later edit):
    # using it must be asked for, not a silent fallback.
    import tempfile
    from mmengine.config import Config
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))  # mmengine's fromstring left files
    cfg = Config.fromfile(osp.join(ROOT, TOY_CFG))
    with pytest.raises(InputError, match=why) as e:
        facts.config_metadata(cfg, meta, flops=False, checkpoint='w/m_20261215-0123abcd.pth')
    msg = str(e.value)
    assert '\n' not in msg and 'w/m_20261215-0123abcd.pth' in msg and 'config_fallback' in msg
    assert list(tmp_path.iterdir()) == []
    md, notes = facts.config_metadata(cfg, meta, flops=False, config_fallback=True)
    assert md['Batch Size'] == cfg.train_dataloader.batch_size  # the file's own value
    assert any('config file' in n for n in notes)


def test_update_model_entry_refuses_bad_checkpoints_and_collections(zoo_repo, tmp_path):
    root, ckpt, sha = zoo_repo
    meta = str(root / 'configs/pose/metafile.yml')
    cfg = str(root / TOY_CFG)
    plain = tmp_path / 'epoch_2.pth'  # the unpublished file
    with pytest.raises(InputError, match='not a published name'):
        mf.update_model_entry(meta, 'toy', cfg, checkpoint=str(plain), flops=False)
    url = 'https://example.org/' + osp.basename(ckpt)
    with pytest.raises(InputError, match='a URL needs --sha256'):
        mf.update_model_entry(meta, 'toy', cfg, checkpoint=url, flops=False)
    with pytest.raises(InputError, match='name promises sha256'):
        mf.update_model_entry(meta, 'toy', cfg, checkpoint=url, sha256='f' * 64, flops=False)
    entry, _ = mf.update_model_entry(meta, 'toy', cfg, checkpoint=url, sha256=sha, flops=False)
    assert entry['Weights'] == url and entry['Weights SHA256'] == sha
    with pytest.raises(InputError, match="no Collection 'SIKR'"):
        mf.update_model_entry(meta, 'toy', cfg, collection='SIKR', flops=False)
    outside = tmp_path / 'elsewhere.py'
    shutil.copy(cfg, outside)
    with pytest.raises(InputError, match='not inside the repository'):
        mf.update_model_entry(meta, 'toy', str(outside), flops=False)


def test_openmim_reads_the_shipped_index_and_finds_every_model(tmp_path):
    """Build the package as a wheel would be (setup.py build_py) and read its
    .mim/model-index.yml with mim's own loader and table."""
    from mim.commands.search import convert2df
    from modelindex.load_model_index import load
    build = tmp_path / 'build'
    res = subprocess.run([sys.executable, 'setup.py', '-q', 'egg_info', '--egg-base', str(tmp_path),
                          'build_py', '--build-lib', str(build)],  # nothing written in the checkout
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    mim_dir = build / 'lowlight_mm' / '.mim'
    index = load(str(mim_dir / 'model-index.yml'))
    assert index.check(silent=True) == []

    expected = {}  # independently: the metafiles' YAML, read here
    for rel in yaml.safe_load(open(osp.join(ROOT, 'model-index.yml')))['Import']:
        for m in yaml.safe_load(open(osp.join(ROOT, rel)))['Models']:
            expected[m['Name']] = m
    assert expected, 'the metafiles list no model'
    models = {m.name: m for m in index.models}
    assert set(models) == set(expected)
    table = convert2df(index)
    for name, m in models.items():
        assert osp.isfile(mim_dir / m.config), m.config  # where mim download looks
        assert table.loc[name, 'config'] == m.config
        if expected[name].get('Results'):  # measured here: must be published
            assert m.weights and table.loc[name, 'weight'] == m.weights
            assert osp.basename(m.weights).endswith(
                f'-{expected[name]["Weights SHA256"][:8]}.pth')
        else:  # only the paper's figures: nothing trained here, nothing published
            assert expected[name].get('Paper Results') and not m.weights


def test_paper_results_render_only_in_their_column(tmp_path):
    root = tmp_path / 'r'
    (root / 'configs/pose').mkdir(parents=True)
    data = dict(COLLECTIONS, Models=[{
        'Name': 'm', 'Config': 'configs/pose/m.py', 'In Collection': 'SimpleBaseline2D',
        'Metadata': {'Training Data': 'toy', 'Parameters': 1500000},
        'Results': [{'Task': 'T', 'Dataset': 'D', 'Metrics': {'AP': 0.111, 'AR': 0.2}}],
        'Weights': 'w/m_20261215-0123abcd.pth', 'Weights SHA256': '0123abcd' + '0' * 56,
        'Paper Results': [{'Task': 'T', 'Dataset': 'ARID-5', 'Metrics': {'Top 1': 42.63},
                           'Source': 'the paper'}]}])
    (root / 'configs/pose/metafile.yml').write_text(yaml.safe_dump(data))
    (root / 'model-index.yml').write_text('Import:\n- configs/pose/metafile.yml\n')
    block = zoo.render_readme_block(str(root / 'model-index.yml'))
    lines = block.splitlines()
    assert lines[0] == zoo.MARK_START and lines[-1] == zoo.MARK_END
    header = [c.strip() for c in lines[3].strip('|').split('|')]
    row = [c.strip() for c in lines[5].strip('|').split('|')]
    measured, paper = header.index('Measured here'), header.index(
        'Reported by the paper (not measured here)')
    assert row[measured] == 'D: AP 0.111'  # README: the headline metric only
    assert row[paper] == 'ARID-5: Top 1 42.63 (the paper)'
    assert sum('42.63' in c for c in row) == 1
    doc = zoo.render_model_zoo(str(root / 'model-index.yml')).splitlines()
    head = next(i for i, ln in enumerate(doc) if ln.startswith('| Model |'))
    cols = [c.strip() for c in doc[head].strip('|').split('|')]
    cells = [c.strip() for c in doc[head + 2].strip('|').split('|')]
    assert cells[cols.index('Measured here')] == 'D: AP 0.111, AR 0.2'
    assert cells[cols.index('Params')] == '1.50M'
    assert sum('42.63' in c for c in cells) == 1 and '42.63' in cells[cols.index(
        'Reported by the paper (not measured here)')]
    text = f'intro\n{zoo.MARK_START}\nold\n{zoo.MARK_END}\nrest\n'
    assert zoo.replace_block(text, block) == f'intro\n{block}\nrest\n'


def test_the_zoo_doc_shows_iterations_and_how_each_model_was_trained(tmp_path):
    root = tmp_path / 'r'
    (root / 'configs/pose').mkdir(parents=True)
    base = {'Config': 'configs/pose/m.py', 'In Collection': 'SimpleBaseline2D'}
    data = dict(COLLECTIONS, Models=[
        dict(base, Name='it', Metadata={'Iterations': 1950, 'Batch Size': 32,
                                        'Training Resources': '1 CPU thread, 41 min'}),
        dict(base, Name='ep', Metadata={'Epochs': 12}),
        dict(base, Name='none', Metadata={})])
    (root / 'configs/pose/metafile.yml').write_text(yaml.safe_dump(data))
    (root / 'model-index.yml').write_text('Import:\n- configs/pose/metafile.yml\n')
    doc = zoo.render_model_zoo(str(root / 'model-index.yml')).splitlines()
    head = next(i for i, ln in enumerate(doc) if ln.startswith('| Model |'))
    col = [c.strip() for c in doc[head].strip('|').split('|')].index('Epochs / iterations')
    cells = [[c.strip() for c in doc[head + 2 + k].strip('|').split('|')][col] for k in range(3)]
    assert cells == ['1950 it', '12', '']
    assert doc[doc.index('How they were trained:') + 2:] == ['- **it**: 1 CPU thread, 41 min']


def test_docs_and_readme_agree_with_the_metafiles():
    """docs/model_zoo.md and README's model-zoo block are what the metafiles render to."""
    index = osp.join(ROOT, 'model-index.yml')
    doc = open(osp.join(ROOT, 'docs', 'model_zoo.md')).read()
    assert doc == zoo.render_model_zoo(index) + '\n', \
        'docs/model_zoo.md is stale: run tools/misc/update_metafile.py --render'
    readme = open(osp.join(ROOT, 'README.md')).read()
    if zoo.MARK_START in readme:
        assert zoo.replace_block(readme, zoo.render_readme_block(index)) == readme, \
            "README's model-zoo block is stale: run tools/misc/update_metafile.py --render"


@pytest.mark.parametrize('config, shape', [
    # TopdownAffine input_size=(96, 128) is (w, h)
    ('configs/pose/td-hm_res18_toy-128x96.py', (1, 3, 128, 96)),
    # 1 clip, FormatGCNInput num_person=2, clip_len=48, COCO layout: 17 joints, (x, y, score)
    ('configs/action/stgcn_toy5-keypoint-2d.py', (1, 1, 2, 48, 17, 3)),
])
def test_flops_input_follows_the_test_pipeline(config, shape):
    from mmengine.config import Config
    (x, _), reason = facts._flops_input(Config.fromfile(osp.join(ROOT, config)))
    assert reason is None and tuple(x.shape) == shape


def test_test_pipeline_and_training_data_through_dataset_wrappers():
    from mmengine.config import Config
    pipe = [dict(type='UniformSampleFrames', clip_len=8), dict(type='FormatGCNInput')]
    cfg = Config(dict(
        test_dataloader=dict(dataset=dict(type='RepeatDataset', times=1,
                                          dataset=dict(type='PoseDataset', pipeline=pipe))),
        test_pipeline=[dict(type='Other')]))
    assert facts._test_pipeline(cfg)[0]['clip_len'] == 8
    assert facts._find_transform(facts._test_pipeline(cfg), 'FormatGCNInput') == pipe[1]
    assert facts._test_pipeline(Config(dict(test_pipeline=pipe)))[1]['type'] == 'FormatGCNInput'
    train = dict(type='ConcatDataset', datasets=[
        dict(type='RepeatDataset', times=2, dataset=dict(type='A', data_root='d/',
                                                         ann_file='a.json')),
        dict(type='B', ann_file='b.pkl', mode='val'), dict()])
    assert facts._dataset_names(train) == "A d/a.json + B b.pkl (mode='val')"
    assert facts._dataset_names(dict(type='ConcatDataset', datasets=[dict()])) is None


def test_paper_results_text_is_checked():
    rows = [{'Task': 'T', 'Dataset': 'ARID-5', 'Metrics': {'Top 1': 42.63}, 'Source': 's'}]
    assert mf.parse_paper_results(json.dumps(rows)) == rows
    with pytest.raises(InputError, match=r'^--paper-results: not JSON \('):
        mf.parse_paper_results('{"a"')
    for bad in ('[1]', '{"Task": "T"}', '[{"Task": "T", "Dataset": "D"}]'):
        with pytest.raises(InputError) as e:
            mf.parse_paper_results(bad)
        assert str(e.value) == ('--paper-results: expected a JSON list of '
                                '{"Task", "Dataset", "Metrics", "Source"} objects')


def test_render_zoo_files_writes_what_differs_and_checks_without_writing(tmp_path):
    root = tmp_path / 'r'
    (root / 'configs/pose').mkdir(parents=True)
    data = dict(COLLECTIONS, Models=[{'Name': 'm', 'Config': 'configs/pose/m.py',
                                      'In Collection': 'SimpleBaseline2D',
                                      'Metadata': {'Training Data': 'toy'}}])
    (root / 'configs/pose/metafile.yml').write_text(yaml.safe_dump(data))
    index = str(root / 'model-index.yml')
    (root / 'model-index.yml').write_text('Import:\n- configs/pose/metafile.yml\n')
    readme, doc = root / 'README.md', root / 'model_zoo.md'
    readme.write_text(f'top\n{zoo.MARK_START}\nold\n{zoo.MARK_END}\nend\n')
    want_block = zoo.render_readme_block(index)
    stale, block, notes = zoo.render_zoo_files(index, str(readme), str(doc), write=False)
    assert (stale, block, notes) == ([str(doc), str(readme)], want_block, [])
    assert not doc.exists() and '\nold\n' in readme.read_text()  # nothing written
    assert zoo.render_zoo_files(index, str(readme), str(doc))[0] == [str(doc), str(readme)]
    assert doc.read_text() == zoo.render_model_zoo(index) + '\n'
    assert readme.read_text() == f'top\n{want_block}\nend\n'
    assert zoo.render_zoo_files(index, str(readme), str(doc), write=False)[0] == []
    readme.write_text('no markers\n')
    stale, _, notes = zoo.render_zoo_files(index, str(readme), str(doc))
    assert stale == [] and readme.read_text() == 'no markers\n'
    assert notes == [f'{readme}: no model-zoo markers; block not written there']
    with pytest.raises(InputError, match='no such model index'):
        zoo.render_zoo_files(str(root / 'none.yml'), str(readme), str(doc))
