"""Camera messages in: ``sensor_msgs`` Image / CompressedImage -> BGR pixels; CameraInfo -> intrinsics.

* :func:`decode_image`: ``sensor_msgs/msg/Image`` with encoding ``rgb8``,
  ``bgr8``, ``mono8``, ``rgba8`` or ``bgra8`` (rows ``step`` bytes apart, as
  ``sensor_msgs`` allows padding); any other encoding is refused by name.
* :func:`decode_compressed`: ``sensor_msgs/msg/CompressedImage`` in JPEG or
  PNG. ``format`` is what image_transport's compressed plugin writes
  (``'jpeg'``, ``'png'``, or ``'bgr8; jpeg compressed bgr8'``); a
  ``compressedDepth`` image or another codec is refused by name.
* :func:`intrinsics_from_camera_info`: ``(fx, fy, cx, cy)`` from ``k``, the
  row-major 3x3 camera matrix.

Pure numpy and OpenCV.
"""
from typing import Tuple

import numpy as np

from ..utils.cli import InputError
from .ros2_msgs import CAMERA_INFO_TYPE, COMPRESSED_TYPE, IMAGE_TYPE, deserialize

__all__ = ['RAW_ENCODINGS', 'decode_image', 'decode_compressed', 'decode_image_bytes',
           'intrinsics_from_camera_info']

# encoding -> channels (8 bits each)
RAW_ENCODINGS = {'bgr8': 3, 'rgb8': 3, 'mono8': 1, 'bgra8': 4, 'rgba8': 4}


def decode_image(msg) -> np.ndarray:
    """A ``sensor_msgs/msg/Image`` as BGR pixels.

    Args:
        msg: an :data:`.ros2_msgs.Image` (``data`` bytes or a uint8 array).

    Returns:
        np.ndarray: ``(height, width, 3)`` uint8 BGR (a new array).
    """
    import cv2
    enc = str(msg.encoding)
    if enc not in RAW_ENCODINGS:
        raise InputError(f'sensor_msgs/Image encoding {enc!r} is not supported; expected one '
                         f'of {sorted(RAW_ENCODINGS)}')
    ch = RAW_ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h < 1 or w < 1 or step < w * ch:
        raise InputError(f'sensor_msgs/Image {w}x{h} {enc}: step {step} is less than width x '
                         f'{ch} bytes (or the size is empty)')
    data = np.frombuffer(msg.data, np.uint8) if isinstance(msg.data, (bytes, bytearray,
                                                                        memoryview)) \
        else np.asarray(msg.data, np.uint8).reshape(-1)
    if data.size < step * h:
        raise InputError(f'sensor_msgs/Image {w}x{h} {enc}: {data.size} data bytes, expected '
                         f'step x height = {step * h}')
    img = data[:step * h].reshape(h, step)[:, :w * ch].reshape(h, w, ch)
    if enc == 'bgr8':
        return img.copy()
    code = {'rgb8': cv2.COLOR_RGB2BGR, 'mono8': cv2.COLOR_GRAY2BGR,
            'bgra8': cv2.COLOR_BGRA2BGR, 'rgba8': cv2.COLOR_RGBA2BGR}[enc]
    return cv2.cvtColor(np.ascontiguousarray(img), code)


def decode_compressed(msg) -> np.ndarray:
    """A ``sensor_msgs/msg/CompressedImage`` (JPEG or PNG) as ``(H, W, 3)`` uint8 BGR."""
    import cv2
    fmt = str(msg.format)
    low = fmt.lower()
    if 'compresseddepth' in low or not any(k in low for k in ('jpeg', 'jpg', 'png')):
        raise InputError(f'sensor_msgs/CompressedImage format {fmt!r} is not supported; '
                         "expected JPEG or PNG ('jpeg', 'png', or image_transport's "
                         "'bgr8; jpeg compressed bgr8')")
    buf = np.asarray(np.frombuffer(msg.data, np.uint8) if isinstance(
        msg.data, (bytes, bytearray, memoryview)) else msg.data, np.uint8).reshape(-1)
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
    if img is None:
        raise InputError(f'sensor_msgs/CompressedImage ({fmt!r}, {buf.size} bytes): OpenCV '
                         'cannot decode it')
    return img


def decode_image_bytes(data: bytes, typename: str):
    """CDR bytes of an Image or CompressedImage -> ``(header, (H, W, 3) uint8 BGR)``."""
    if typename == IMAGE_TYPE:
        msg = deserialize(data, typename)
        return msg.header, decode_image(msg)
    if typename == COMPRESSED_TYPE:
        msg = deserialize(data, typename)
        return msg.header, decode_compressed(msg)
    raise InputError(f'image topic type must be {IMAGE_TYPE} or {COMPRESSED_TYPE}, got '
                     f'{typename}')


def intrinsics_from_camera_info(msg) -> Tuple[float, float, float, float]:
    """``(fx, fy, cx, cy)`` in pixels from a ``sensor_msgs/msg/CameraInfo`` (or its CDR bytes).

    ``k`` is the row-major 3x3 matrix ``[fx 0 cx; 0 fy cy; 0 0 1]``; a camera
    driver that is not calibrated sends zeros, which is refused.
    """
    if isinstance(msg, (bytes, bytearray, memoryview)):
        msg = deserialize(msg, CAMERA_INFO_TYPE)
    k = np.asarray(msg.k, np.float64).reshape(-1)
    if k.size != 9 or not np.isfinite(k).all() or k[0] <= 0 or k[4] <= 0:
        raise InputError(f'sensor_msgs/CameraInfo k = {k.tolist()} has no focal length (the '
                         'camera is not calibrated); give camera_intrinsics FX FY CX CY')
    return float(k[0]), float(k[4]), float(k[2]), float(k[5])
