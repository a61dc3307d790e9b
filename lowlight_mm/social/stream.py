"""Streaming glue: ActionStream events -> a costmap every N frames (+ a side-by-side video).

:class:`CostmapWriter` consumes the event dicts of
:class:`lowlight_mm.apis.ActionStream`::

    {'frame': int, 'time': float seconds,
     'tracks': [{'id': int, 'bbox': [x1, y1, x2, y2], 'keypoints': [[x, y]] * 17,
                 'scores': [17 floats], 'action': str or None,
                 'action_prob': float or None, 'velocity': [vx, vy] px/s,
                 'action_age': int frames}]}

Per track it keeps the floor positions (foot point through the camera
model, :mod:`.camera`) of the last ``velocity_window_s`` seconds, and from
them the velocity in m/s (least-squares slope). The event's own ``velocity``
is in pixels per second, which perspective makes meaningless on the floor;
it is not used. A person who stops keeps their last heading.

Every ``every`` frames (from the first event on) it writes
``<prefix>_<frame:06d>.yaml/.pgm`` (nav2 map_server) and ``.png`` (the
picture) into ``out_dir``, each atomically, and, when ``video`` is given,
appends ``camera frame | latest costmap picture`` to that video for every
event that comes with its frame. The
video goes to a temporary file that is renamed onto ``video`` by
:meth:`CostmapWriter.close` (also on leaving a ``with`` block), so a video
path never holds a half-written file.

People whose foot point has no floor point (above the horizon) are left out
of that frame and counted in :attr:`CostmapWriter.dropped`.
"""
import os
import os.path as osp
from typing import Optional

import numpy as np

from ..fileio import atomic_path, owned_temp
from ..utils.cli import InputError
from .camera import FloorTracks, GroundCamera, foot_point
from .costmap import GridSpec, Person, SocialCostmap
from .nav2 import render_costmap, save_map

__all__ = ['CostmapWriter']


def _imwrite(path, img):
    import cv2
    if not cv2.imwrite(path, img):
        raise InputError(f'{path}: OpenCV could not write the image')


class CostmapWriter:
    """Turn ActionStream events into nav2 costmaps on disk (module doc).

    Args:
        out_dir (str): where the maps go.
        camera (GroundCamera): image -> floor model.
        grid (GridSpec): the costmap grid (floor frame of ``camera``).
        layer (SocialCostmap, optional): the cost layer; default the action
            profiles with nav2_social_costmap_plugin's 0.1 m/s still-threshold
            (tracked foot points jitter).
        every (int): write a map on the first event and then whenever at
            least this many frames have passed since the last map.
        static_map (np.ndarray, optional): ``(height, width)`` uint8 costs.
        mode (str): nav2 map mode, ``'trinary'``, ``'scale'`` or ``'raw'``
            (raw keeps every occupancy level; see :mod:`.nav2`).
        negate (bool), occupied_thresh, free_thresh: of the map YAML.
        prefix (str): file name prefix.
        video (str, optional): side-by-side video path (``.mp4``/``.avi``).
        fps (float): the video's frame rate.
        fourcc (str): the video codec.
        ankle_thr (float): ankle score needed to use the ankles as foot point.
        velocity_window_s (float): seconds of history for the velocity.
        forget_s (float): drop a track not seen for this long.
        write_png (bool): also write the picture beside each map.
    """

    def __init__(self, out_dir: str, camera: GroundCamera, grid: GridSpec,
                 layer: Optional[SocialCostmap] = None, every: int = 10, static_map=None,
                 mode: str = 'raw', negate: bool = False, occupied_thresh: float = 0.65,
                 free_thresh: float = 0.25, prefix: str = 'costmap',
                 video: Optional[str] = None, fps: float = 10.0, fourcc: str = 'mp4v',
                 ankle_thr: float = 0.3, velocity_window_s: float = 1.0,
                 forget_s: float = 2.0, write_png: bool = True):
        if int(every) < 1:
            raise InputError(f'CostmapWriter: every must be >= 1, got {every}')
        self.out_dir, self.camera, self.grid = out_dir, camera, grid
        self.layer = layer if layer is not None else SocialCostmap(speed_threshold=0.1)
        self.every, self.static_map = int(every), static_map
        self.map_kwargs = dict(mode=mode, negate=negate, occupied_thresh=occupied_thresh,
                               free_thresh=free_thresh)
        if video and not (isinstance(fourcc, str) and len(fourcc) == 4):
            # checked here, before any temporary file: cv2.VideoWriter_fourcc would
            # raise a bare TypeError on the first frame
            raise InputError(f'CostmapWriter: fourcc must be 4 characters (e.g. '
                             f"'mp4v', 'MJPG', 'avc1'), got {fourcc!r}")
        self.prefix, self.video, self.fps, self.fourcc = prefix, video, float(fps), fourcc
        self.ankle_thr = ankle_thr
        self.write_png = write_png
        self.floor = FloorTracks(velocity_window_s, forget_s, self.layer.speed_threshold)
        self.written = []     # yaml paths, in order
        self.dropped = 0      # people without a floor point
        self.people = []      # the people of the last event
        self._vw = None
        self._vtmp = None
        self._vsize = None
        self._picture = None
        self._last_map = None
        os.makedirs(out_dir, exist_ok=True)

    # -- context manager ---------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        # A stream that failed leaves no half-written video behind.
        self.close(discard=exc_type is not None)
        return False

    # -- per event -----------------------------------------------------------
    def _people(self, event):
        try:
            frame, t = int(event['frame']), float(event['time'])
            tracks = event['tracks']
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(f'CostmapWriter: event needs frame (int), time (s) and tracks, '
                             f'got keys {sorted(event) if isinstance(event, dict) else event} '
                             f'({e})') from None
        people = []
        for tr in tracks:
            try:
                tid = int(tr['id'])
                uv = foot_point(tr['bbox'], tr.get('keypoints'), tr.get('scores'),
                                self.ankle_thr)
            except (KeyError, TypeError, ValueError) as e:
                raise InputError(f'CostmapWriter: frame {frame}: track needs id and bbox '
                                 f'({e})') from None
            xy = self.camera.image_to_ground(uv)
            if not np.isfinite(xy).all():
                self.dropped += 1
                continue
            v, heading = self.floor.step(tid, t, xy)
            people.append(Person(float(xy[0]), float(xy[1]), heading=heading,
                                 velocity=(float(v[0]), float(v[1])), action=tr.get('action'),
                                 prob=tr.get('action_prob')))
        self.floor.forget(t)
        return frame, people

    def update(self, event: dict, frame_bgr: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
        """Consume one event (and optionally its camera frame).

        Returns:
            np.ndarray or None: the ``(height, width)`` uint8 costmap when this
            frame wrote one, else None.
        """
        frame, people = self._people(event)
        self.people = people
        cost = None
        # frames since the last map, not frame % every: a stream that skips
        # frames (a stride, a dropped frame) still gets a map every N frames
        if self._last_map is None or frame - self._last_map >= self.every:
            self._last_map = frame
            cost = self.layer(people, self.grid, self.static_map)
            stem = osp.join(self.out_dir, f'{self.prefix}_{frame:06d}')
            save_map(stem + '.yaml', cost, self.grid, **self.map_kwargs)
            self.written.append(stem + '.yaml')
            if self.write_png or self.video:
                self._picture = render_costmap(cost, self.grid, people, self.static_map)
            if self.write_png:
                with atomic_path(stem + '.png') as tmp:
                    _imwrite(tmp, self._picture)
        if self.video and frame_bgr is not None:
            if self._picture is None:  # before the first map: an empty one
                empty = self.layer([], self.grid, self.static_map)
                self._picture = render_costmap(empty, self.grid, (), self.static_map)
            self._append_video(frame_bgr, self._picture)
        return cost

    def _append_video(self, frame_bgr, picture):
        import cv2
        frame = np.asarray(frame_bgr)
        if frame.ndim == 2:
            frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        h = frame.shape[0]
        pw = max(1, int(round(picture.shape[1] * h / picture.shape[0])))
        side = np.concatenate([frame.astype(np.uint8),
                               cv2.resize(picture, (pw, h), interpolation=cv2.INTER_AREA)], axis=1)
        if self._vw is None:
            # named for this process, so a rerun after kill -9 sweeps it (fileio.owned_temp)
            tmp = owned_temp(osp.dirname(osp.abspath(self.video)),
                             suffix=osp.splitext(self.video)[1] or '.mp4')
            try:
                size = (side.shape[1], side.shape[0])
                vw = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*self.fourcc), self.fps, size)
                if not vw.isOpened():
                    raise InputError(f'{self.video}: OpenCV cannot open a {self.fourcc!r} '
                                     'video writer')
            except BaseException:
                # no writer yet, so close(discard=True) would not remove it: do it here
                if osp.exists(tmp):
                    os.remove(tmp)
                raise
            self._vw, self._vtmp, self._vsize = vw, tmp, size
        if (side.shape[1], side.shape[0]) != self._vsize:
            side = cv2.resize(side, self._vsize, interpolation=cv2.INTER_AREA)
        self._vw.write(side)

    def close(self, discard: bool = False):
        """Finish the video: rename it into place, or delete it. Safe to call twice.

        Args:
            discard (bool): delete the partial video instead (what ``with``
                does when its block raised); a file already at ``video``
                is then left as it was.
        """
        if self._vw is not None:
            self._vw.release()
            self._vw = None
            if discard:
                os.remove(self._vtmp)
            else:
                os.replace(self._vtmp, self.video)
            self._vtmp = None
