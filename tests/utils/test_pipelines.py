"""lowlight_mm.utils.pipelines: a dataset config's pipeline through wrappers."""
import pytest

from lowlight_mm.utils.pipelines import find_pipeline, find_transform, iter_datasets

PIPE_A = [dict(type='PreNormalize2D'), dict(type='KeypointScoreFilter', threshold=0.3)]
PIPE_B = [dict(type='UniformSampleFrames', clip_len=8)]


def test_plain_dataset():
    ds = dict(type='PoseDataset', ann_file='a.pkl', pipeline=PIPE_A)
    assert find_pipeline(ds) == ((), PIPE_A)
    assert list(iter_datasets(ds)) == [((), ds)]


@pytest.mark.parametrize('wrapper', ['RepeatDataset', 'ClassBalancedDataset'])
def test_dataset_wrapper(wrapper):
    inner = dict(type='PoseDataset', pipeline=PIPE_A)
    ds = dict(type=wrapper, times=3, dataset=inner)
    assert find_pipeline(ds) == (('dataset',), PIPE_A)


def test_concat_of_wrapped_takes_first_with_a_pipeline_depth_first():
    first = dict(type='PoseDataset', ann_file='no_pipeline.pkl')
    second = dict(type='PoseDataset', pipeline=PIPE_B)
    third = dict(type='PoseDataset', pipeline=PIPE_A)
    ds = dict(type='ConcatDataset',
              datasets=[first, dict(type='RepeatDataset', times=2, dataset=second), third])
    assert [p for p, _ in iter_datasets(ds)] == [('datasets', 0), ('datasets', 1, 'dataset'),
                                                ('datasets', 2)]
    assert find_pipeline(ds) == (('datasets', 1, 'dataset'), PIPE_B)


def test_path_prefix():
    ds = dict(type='RepeatDataset', dataset=dict(pipeline=PIPE_A))
    assert [p for p, _ in iter_datasets(ds, ('test_dataloader', 'dataset'))] == [
        ('test_dataloader', 'dataset', 'dataset')]


def test_no_pipeline_raises_keyerror():
    with pytest.raises(KeyError):
        find_pipeline(dict(type='RepeatDataset', dataset=dict(type='PoseDataset')))


def test_mmengine_config_dicts():
    from mmengine.config import Config
    cfg = Config(dict(test_dataloader=dict(dataset=dict(
        type='RepeatDataset', times=1, dataset=dict(type='PoseDataset', pipeline=PIPE_A)))))
    path, pipeline = find_pipeline(cfg.test_dataloader.dataset)
    assert path == ('dataset',)
    assert pipeline[1]['threshold'] == 0.3


def test_find_transform():
    assert find_transform(PIPE_A, 'KeypointScoreFilter') == 1
    assert find_transform(PIPE_A, 'PreNormalize2D') == 0
    assert find_transform(PIPE_A, 'FormatGCNInput') is None
    assert find_transform(None, 'PreNormalize2D') is None
    assert find_transform([dict(type='X'), dict(type='X')], 'X') == 0
    assert find_transform([dict(type='Y'), dict(type='mmpose.X')], 'X') == 1  # scoped name
    assert find_transform([dict(type='mmpose.XX')], 'X') is None


def test_model_test_pipeline_reads_through_a_wrapped_test_set():
    from lowlight_mm.utils import pipelines
    inner = dict(type='PoseDataset', pipeline=PIPE_A)
    assert pipelines.model_test_pipeline(
        dict(test_dataloader=dict(dataset=dict(type='RepeatDataset', dataset=inner)))) is PIPE_A
    assert pipelines.model_test_pipeline(dict(test_dataloader=dict(dataset=inner))) is PIPE_A
