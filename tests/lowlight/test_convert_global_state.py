"""An in-process conversion leaves the caller's OpenCV threads and no worker state."""
import os.path as osp

import cv2
import pytest

from lowlight_mm.datasets import toy
from lowlight_mm.lowlight import twin
from lowlight_mm.lowlight.convert import convert_coco_to_night


@pytest.fixture(scope='module')
def split(tmp_path_factory):
    root = str(tmp_path_factory.mktemp('conv_state'))
    toy.make_split(root, 'train', 2, seed=3)
    return dict(ann=osp.join(root, 'annotations', 'toy_train.json'),
                img_dir=osp.join(root, 'images', 'train'))


@pytest.fixture
def three_threads():
    saved = cv2.getNumThreads()
    cv2.setNumThreads(3)
    assert cv2.getNumThreads() == 3
    yield 3
    cv2.setNumThreads(saved)


def test_in_process_conversion_keeps_the_callers_opencv_threads(split, tmp_path, three_threads):
    res = convert_coco_to_night(split['ann'], split['img_dir'], str(tmp_path / 'n.json'),
                                str(tmp_path / 'night'), backend='isp', seed=5, workers=1,
                                progress=False, log=None)
    assert res.n_ok == 2
    assert cv2.getNumThreads() == three_threads
    assert twin._WORKER == {}  # no backend or paths kept alive after the run


class Boom:
    """A per-image backend that fails with an error the converter does not catch."""

    name = 'boom'
    batch_size = 1
    parallel = True

    def settings(self):
        return dict(backend=self.name)

    def __call__(self, img_bgr, key):
        raise KeyError('boom')

    def batch(self, imgs_bgr, keys):
        return [self(img, key) for img, key in zip(imgs_bgr, keys)]


def test_a_failing_in_process_conversion_releases_its_state(split, tmp_path, three_threads):
    with pytest.raises(KeyError, match='boom'):
        convert_coco_to_night(split['ann'], split['img_dir'], str(tmp_path / 'n.json'),
                              str(tmp_path / 'night'), backend=Boom(), workers=1,
                              progress=False, log=None)
    assert cv2.getNumThreads() == three_threads
    assert twin._WORKER == {}
