"""The node's input side: images and CameraInfo from rosbags' CDR, rosbag2 reading, stamp order.

Every message here is serialised by rosbags and every bag written by rosbags'
own rosbag2 writer, so the decoder and the reader are checked against a codec
and a writer that share none of their code.
"""
import pathlib

import cv2
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from lowlight_mm.social import ros2_msgs as m
from lowlight_mm.social.bag_reader import BagReader, StampOrder, stamp_ordered
from lowlight_mm.social.images import decode_image_bytes, intrinsics_from_camera_info
from lowlight_mm.utils.cli import InputError

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types


def _header(ns):
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
        frame_id='camera')


def _raw(img, encoding, ns=5, pad=0):
    """rosbags' CDR of a sensor_msgs/Image with ``pad`` bytes after each row."""
    h, w = img.shape[:2]
    rows = img.reshape(h, -1)
    step = rows.shape[1] + pad
    data = np.zeros((h, step), np.uint8)
    data[:, :rows.shape[1]] = rows
    msg = T['sensor_msgs/msg/Image'](header=_header(ns), height=h, width=w, encoding=encoding,
                                     is_bigendian=0, step=step, data=data.reshape(-1))
    return bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/Image'))


def _compressed(buf, fmt, ns=5):
    msg = T['sensor_msgs/msg/CompressedImage'](header=_header(ns), format=fmt,
                                               data=np.frombuffer(bytes(buf), np.uint8).copy())
    return bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/CompressedImage'))


@pytest.fixture(scope='module')
def bgr():
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (6, 7, 3), dtype=np.uint8)


def test_raw_encodings_decode_to_the_same_bgr(bgr):
    ns = 1_700_000_000_000_000_001
    header, got = decode_image_bytes(_raw(bgr, 'bgr8', ns, pad=3), 'sensor_msgs/msg/Image')
    assert np.array_equal(got, bgr)
    assert (header.stamp.sec, header.stamp.nanosec, header.frame_id) == (1_700_000_000, 1,
                                                                          'camera')
    rgb = bgr[:, :, ::-1].copy()
    assert np.array_equal(decode_image_bytes(_raw(rgb, 'rgb8'), 'sensor_msgs/msg/Image')[1],
                          bgr)
    rgba = np.concatenate([rgb, np.full(rgb.shape[:2] + (1,), 9, np.uint8)], axis=2)
    assert np.array_equal(decode_image_bytes(_raw(rgba, 'rgba8', pad=1),
                                             'sensor_msgs/msg/Image')[1], bgr)
    gray = bgr[:, :, 1].copy()
    got = decode_image_bytes(_raw(gray, 'mono8', pad=2), 'sensor_msgs/msg/Image')[1]
    assert got.shape == (6, 7, 3) and all(np.array_equal(got[:, :, c], gray) for c in range(3))


def test_unsupported_encodings_and_formats_are_named(bgr):
    with pytest.raises(InputError, match=r"encoding '16UC1' is not supported; expected one of "
                                         r"\['bgr8', 'bgra8', 'mono8', 'rgb8', 'rgba8'\]"):
        decode_image_bytes(_raw(bgr[:, :, :2].copy(), '16UC1'), 'sensor_msgs/msg/Image')
    with pytest.raises(InputError, match=r"format 'png; compressedDepth' is not supported"):
        decode_image_bytes(_compressed(b'\x00' * 8, 'png; compressedDepth'),
                           'sensor_msgs/msg/CompressedImage')
    with pytest.raises(InputError, match=r"format 'theora' is not supported"):
        decode_image_bytes(_compressed(b'\x00' * 8, 'theora'), 'sensor_msgs/msg/CompressedImage')
    with pytest.raises(InputError, match='OpenCV cannot decode it'):
        decode_image_bytes(_compressed(b'\x00' * 8, 'jpeg'), 'sensor_msgs/msg/CompressedImage')
    with pytest.raises(InputError, match='is truncated'):
        decode_image_bytes(_raw(bgr, 'bgr8')[:40], 'sensor_msgs/msg/Image')


def test_compressed_png_and_jpeg(bgr):
    ok, png = cv2.imencode('.png', bgr)
    got = decode_image_bytes(_compressed(png, 'png'), 'sensor_msgs/msg/CompressedImage')[1]
    assert np.array_equal(got, bgr)   # PNG is lossless
    ok, jpg = cv2.imencode('.jpg', bgr)
    got = decode_image_bytes(_compressed(jpg, 'bgr8; jpeg compressed bgr8'),
                             'sensor_msgs/msg/CompressedImage')[1]
    assert np.array_equal(got, cv2.imdecode(jpg, cv2.IMREAD_COLOR))


def test_camera_info_intrinsics_from_rosbags_bytes():
    k = np.array([525.0, 0, 319.5, 0, 526.0, 239.5, 0, 0, 1])
    msg = T['sensor_msgs/msg/CameraInfo'](
        header=_header(3), height=480, width=640, distortion_model='plumb_bob',
        d=np.array([0.1, -0.2, 0, 0, 0.05]), k=k, r=np.eye(3).reshape(-1),
        p=np.arange(12, dtype=np.float64), binning_x=1, binning_y=2,
        roi=T['sensor_msgs/msg/RegionOfInterest'](x_offset=1, y_offset=2, height=3, width=4,
                                                  do_rectify=True))
    raw = bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/CameraInfo'))
    assert intrinsics_from_camera_info(raw) == (525.0, 526.0, 319.5, 239.5)
    ours = m.deserialize(raw, 'sensor_msgs/msg/CameraInfo')
    assert ours.d.tolist() == [0.1, -0.2, 0, 0, 0.05] and ours.p.tolist() == list(range(12))
    assert (ours.binning_y, ours.roi.width, ours.roi.do_rectify) == (2, 4, True)
    assert m.serialize(ours) == raw   # and back, byte for byte
    msg.k[:] = 0
    with pytest.raises(InputError, match='not calibrated'):
        intrinsics_from_camera_info(bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/CameraInfo')))


def test_cdr_header_other_than_little_endian_plain_is_refused():
    raw = bytearray(_compressed(b'\x01', 'jpeg'))
    raw[1] = 0x00   # big-endian CDR
    with pytest.raises(InputError, match=r'big-endian CDR \(header 0000\)'):
        m.deserialize(bytes(raw), 'sensor_msgs/msg/CompressedImage')


def _bag(path, stamps, storage, topic='/cam/compressed'):
    with Writer(path, version=8, storage_plugin=storage) as w:
        c = w.add_connection(topic, 'sensor_msgs/msg/CompressedImage', typestore=TS)
        other = w.add_connection('/tf_dummy', 'std_msgs/msg/String', typestore=TS)
        for i, ns in enumerate(stamps):
            # log time in recording order, header stamps as given (a driver's clock)
            w.write(c, 10**9 + i, _compressed(bytes([i]), 'jpeg', ns))
            w.write(other, 10**9 + i, bytes(TS.serialize_cdr(T['std_msgs/msg/String'](
                data='x'), 'std_msgs/msg/String')))
    return path


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_bag_frames_in_stamp_order_with_the_count(tmp_path, storage):
    stamps = [50, 10, 20, 70, 30, 60, 80, 80, 40]
    path = _bag(tmp_path / 'bag', stamps, storage)
    r = BagReader(str(path))
    assert r.storage == ('mcap' if storage == StoragePlugin.MCAP else 'sqlite3')
    assert r.topics() == {'/cam/compressed': 'sensor_msgs/msg/CompressedImage',
                          '/tf_dummy': 'std_msgs/msg/String'}
    order = StampOrder()
    got = list(stamp_ordered(r, '/cam/compressed', order))
    assert [s for s, _ in got] == sorted(stamps)
    # the payload says which recorded message it was: equal stamps keep recording order
    idx = [m.deserialize(d, 'sensor_msgs/msg/CompressedImage').data[0] for _, d in got]
    assert idx == [1, 2, 4, 8, 0, 5, 3, 6, 7]
    # stamps below one seen before: 10, 20 (after 50), 30 (after 70), 60, 40
    assert (order.count, order.out_of_order) == (9, 5)
    # the single file too (no metadata.yaml)
    f = next(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
    assert [s for s, _ in stamp_ordered(BagReader(str(f)), '/cam/compressed')] == sorted(stamps)


def test_bag_without_the_topic_lists_its_topics(tmp_path):
    r = BagReader(str(_bag(tmp_path / 'bag', [1, 2], StoragePlugin.MCAP)))
    with pytest.raises(InputError, match=r'no topic /camera/image_raw in the bag; its topics: '
                                         r'/cam/compressed \(sensor_msgs/msg/CompressedImage\), '
                                         r'/tf_dummy \(std_msgs/msg/String\)'):
        r.topic_type('/camera/image_raw')
    with pytest.raises(InputError, match='/tf_dummy is std_msgs/msg/String, expected one of'):
        r.topic_type('/tf_dummy', ('sensor_msgs/msg/Image',))
    with pytest.raises(InputError, match='no such bag'):
        BagReader(str(tmp_path / 'none'))
    (tmp_path / 'x.bag').write_bytes(b'ROS1')
    with pytest.raises(InputError, match='an .mcap or .db3 file or a bag folder'):
        BagReader(str(tmp_path / 'x.bag'))


def test_people_written_by_our_bag_writer_read_back_by_rosbags(tmp_path):
    """People in our MCAP bag: rosbags reads the bag and decodes the messages (with the
    wg-perception definitions it takes from the bag's own schema)."""
    from lowlight_mm.social.bag import BagWriter
    from lowlight_mm.social.ros2 import TrackedPerson, people_message
    people = [TrackedPerson(7, 1.5, -0.25, heading=0.0, speed=0.4, action='jump', prob=0.875,
                            vx=0.4, vy=-0.1, score=0.625),
              TrackedPerson(9, 3.0, 1.0)]
    msg = people_message(people, m.Time(12, 34), 'odom')
    with BagWriter(str(tmp_path / 'p.mcap')) as bw:
        bw.add_topic('/people', m.PEOPLE_TYPE)
        bw.write('/people', m.serialize(msg), 12 * 10**9 + 34)
    with AnyReader([pathlib.Path(tmp_path / 'p.mcap')]) as r:
        (conn, t, raw), = list(r.messages())
        got = r.deserialize(raw, conn.msgtype)
    assert conn.msgtype == 'people_msgs/msg/People' and t == 12 * 10**9 + 34
    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == \
        (12, 34, 'odom')
    a, b = got.people
    assert (a.name, a.position.x, a.position.y, a.velocity.x, a.velocity.y, a.reliability) == \
        ('7', 1.5, -0.25, 0.4, -0.1, 0.625)
    assert (list(a.tagnames), list(a.tags)) == (['action', 'action_prob'], ['jump', '0.875'])
    # no action yet: no tags; no velocity given: speed 0 along heading 0
    assert (b.name, b.velocity.x, b.velocity.y, list(b.tagnames), b.reliability) == \
        ('9', 0.0, 0.0, [], 1.0)
