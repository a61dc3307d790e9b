"""Helpers shared by tests: the repo root, loading tools/ scripts, the model zoo, toy-world config options."""
import importlib.util
import os.path as osp
import sys

ROOT = osp.dirname(osp.dirname(osp.abspath(__file__)))
TOOLS = osp.join(ROOT, 'tools')


def zoo_model(name):
    """(config, weights), absolute paths, of the model zoo's entry ``name``, as its metafile
    gives them (tests/test_model_zoo.py checks the file and its sha256), so a republished
    checkpoint needs no test edit."""
    import yaml
    with open(osp.join(ROOT, 'model-index.yml')) as f:
        metafiles = yaml.safe_load(f)['Import']
    for rel in metafiles:
        with open(osp.join(ROOT, rel)) as f:
            for m in yaml.safe_load(f)['Models']:
                if m['Name'] == name and m.get('Weights'):
                    return osp.join(ROOT, m['Config']), osp.join(ROOT, m['Weights'])
    raise KeyError(f'no published model {name!r} in the metafiles of model-index.yml')


ZOO_M_B = zoo_model('sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96')  # day
ZOO_M_A = zoo_model('sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96')  # night
ZOO_STGCN = zoo_model('stgcn_toy5-lit-keypoint-2d')


def load_tool(relpath):
    """Import a tools/ script as a module, so its main() can be called."""
    path = osp.join(TOOLS, relpath)
    d = osp.dirname(path)
    if d not in sys.path:  # tools import their siblings (test.py imports train.py)
        sys.path.insert(0, d)
    spec = importlib.util.spec_from_file_location(
        'tool_' + relpath.replace('/', '_')[:-3], path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def toy_cfg_options(root):
    """--cfg-options that point a toy config at the toy world under ``root``."""
    root = str(root).rstrip('/') + '/'
    ann = root + 'annotations/'
    return [f'train_dataloader.dataset.data_root={root}',
            f'val_dataloader.dataset.data_root={root}',
            f'val_dataloader.dataset.bbox_file={ann}toy_val_dets.json',
            f'test_dataloader.dataset.data_root={root}',
            f'test_dataloader.dataset.bbox_file={ann}toy_val_dets.json',
            f'val_evaluator.ann_file={ann}toy_val.json',
            f'test_evaluator.ann_file={ann}toy_val.json',
            'train_dataloader.num_workers=0', 'train_dataloader.persistent_workers=False',
            'val_dataloader.num_workers=0', 'val_dataloader.persistent_workers=False',
            'test_dataloader.num_workers=0', 'test_dataloader.persistent_workers=False']


# configs/pose/td-hm_res18_toy-128x96.py at half its width (ResNet-18 with 32
# base channels, 64-channel deconvolutions): the same tools, head, codec, data
# and schedule at about a quarter of the compute, for tests whose subject is
# the tools' path (training, testing, publishing), not the width.
HALF_WIDTH = {'model.backbone.stem_channels': 32, 'model.backbone.base_channels': 32,
              'model.head.in_channels': 256, 'model.head.deconv_out_channels': (64, 64, 64)}


def cfg_options(mapping):
    """``{key: value}`` as ``--cfg-options`` strings (no spaces: ``(64,64,64)``, ``[3,5]``)."""
    return [f'{k}={v}'.replace(' ', '') for k, v in mapping.items()]


def half_width_options():
    """HALF_WIDTH as --cfg-options strings."""
    return cfg_options(HALF_WIDTH)


# The ROS 2 types rosbags' stores lack, from their upstream .msg files (comments dropped),
# not from the package's copy in lowlight_mm/social/ros2_msgs.py, so the tests that decode
# our bytes with rosbags check that copy: map_msgs from ros-planning/navigation_msgs,
# people_msgs from wg-perception/people (branch ros2).
ROS2_MSGS_NOT_IN_ROSBAGS = {
    'map_msgs/msg/OccupancyGridUpdate': 'std_msgs/Header header\nint32 x\nint32 y\n'
                                        'uint32 width\nuint32 height\nint8[] data\n',
    'people_msgs/msg/Person': 'string name\ngeometry_msgs/Point position\n'
                              'geometry_msgs/Point velocity\nfloat64 reliability\n'
                              'string[] tagnames\nstring[] tags\n',
    'people_msgs/msg/People': 'std_msgs/Header header\npeople_msgs/Person[] people\n',
}


def ros2_typestore():
    """rosbags' ROS 2 Humble typestore with :data:`ROS2_MSGS_NOT_IN_ROSBAGS` registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    ts = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in ROS2_MSGS_NOT_IN_ROSBAGS.items():
        ts.register(get_types_from_msg(text, name))
    return ts
