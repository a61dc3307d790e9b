"""What the online demo writes: annotated frames, JSONL events, a video at the source's rate.

``tools/demo/video_actions.py`` is an argparse wrapper over these:

* :func:`draw_event`: skeletons, boxes, ``#id action`` labels and a
  confidence bar, scaled with the frame height and outlined in black, so
  they stay readable on a 1080p frame and on both dark and bright footage.
* :func:`source_rate`: the frame rate of a video, folder or camera source.
* :class:`EventOutputs`: the JSONL (one whole event a line, flushed), the
  annotated video and any extra sinks (costmaps, ROS 2), each written under
  a temporary name and moved into place when the run ends (a failed run
  leaves the previous files as they were).
"""
import json
import os
import os.path as osp
import shutil
from typing import Optional, Sequence, Tuple

import numpy as np

from ..fileio import owned_temp
from ..utils.cli import InputError
from ..utils.coco_skeleton import COCO_BONES

__all__ = ['draw_scale', 'draw_event', 'source_rate', 'EventOutputs']

# Bright, saturated BGR colours (Tableau-like): visible on dark frames, and on
# bright ones thanks to the black outline drawn under every stroke.
_PALETTE = [(255, 127, 14), (44, 160, 255), (40, 200, 40), (60, 60, 255), (200, 100, 255),
            (0, 215, 255), (255, 80, 200), (180, 255, 0), (255, 200, 0), (0, 140, 255)]


def draw_scale(height: int) -> Tuple[int, float]:
    """Line thickness (px) and font scale for a frame ``height`` pixels high.

    At 240 px: 1 px lines and cv2 font scale 0.4 (text about 10 px tall); both
    grow linearly, so at 1080 px lines are 4-5 px and text about 40 px tall.
    """
    return max(1, int(round(height / 240))), 0.4 * height / 240


def draw_event(img: np.ndarray, event: dict, labels_on: bool = True,
               skeleton: Sequence[Tuple[int, int]] = COCO_BONES) -> np.ndarray:
    """The event's tracks drawn on a copy of ``img``.

    Args:
        img (np.ndarray): ``(H, W, 3)`` uint8 BGR frame.
        event (dict): An :class:`~lowlight_mm.apis.stream.ActionStream` event.
        labels_on (bool): Write the action label and its confidence bar.
        skeleton (list[tuple]): 0-based joint index pairs to connect (default:
            the COCO-17 bones, ``utils.coco_skeleton.COCO_BONES``).

    Returns:
        np.ndarray: ``(H, W, 3)`` uint8 BGR.
    """
    import cv2
    out = img.copy()
    th, fs = draw_scale(out.shape[0])
    edge = th + max(1, th // 2) * 2  # the black outline under each stroke
    for tr in event['tracks']:
        col = _PALETTE[int(tr['id']) % len(_PALETTE)]
        x1, y1, x2, y2 = (int(round(v)) for v in tr['bbox'])
        cv2.rectangle(out, (x1, y1), (x2, y2), (0, 0, 0), edge)
        cv2.rectangle(out, (x1, y1), (x2, y2), col, th)
        kp, sc = tr['keypoints'], tr['scores']
        lines = [((int(round(kp[a][0])), int(round(kp[a][1]))),
                  (int(round(kp[b][0])), int(round(kp[b][1]))))
                 for a, b in skeleton if sc[a] > 0 and sc[b] > 0]
        for p, q in lines:
            cv2.line(out, p, q, (0, 0, 0), edge + th, cv2.LINE_AA)
        for p, q in lines:
            cv2.line(out, p, q, col, th * 2, cv2.LINE_AA)
        text = f"#{tr['id']}"
        if labels_on and tr.get('action') is not None:
            text += f" {tr['action']} {tr['action_prob']:.2f}"
        (tw, tht), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, fs, th)
        bar_h = max(3, th * 3)
        ty = max(tht + base + bar_h + 2, y1 - bar_h - 4)
        cv2.rectangle(out, (x1, ty - tht - base), (x1 + tw, ty + base // 2), (0, 0, 0), -1)
        cv2.putText(out, text, (x1, ty), cv2.FONT_HERSHEY_SIMPLEX, fs, col, th, cv2.LINE_AA)
        if labels_on and tr.get('action') is not None:
            by = ty + base // 2 + 2
            cv2.rectangle(out, (x1, by), (x1 + tw, by + bar_h), (0, 0, 0), -1)
            cv2.rectangle(out, (x1, by), (x1 + int(round(tw * tr['action_prob'])), by + bar_h),
                          col, -1)
    return out


def source_rate(source, fps: Optional[float] = None) -> Tuple[float, str]:
    """The frame rate to write a source's annotated video at, and where it came from.

    Args:
        source: A video path, a folder of frames or a camera index.
        fps (float, optional): The user's ``--fps``; it wins.

    Returns:
        tuple: ``(rate, 'given' | 'container' | 'default')``; folders and
        sources without a rate get 30 (``'default'``).
    """
    if fps:
        return float(fps), 'given'
    if isinstance(source, int) or (isinstance(source, str) and not osp.isdir(source)):
        import cv2
        cap = cv2.VideoCapture(source)
        try:
            rate = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
        finally:
            cap.release()
        if rate and np.isfinite(rate) and 0 < rate < 1000:
            return float(rate), 'container'
    return 30.0, 'default'


class EventOutputs:
    """The files of an online run, each written under a temporary name until it ends.

    Nothing is written at an output path while the run goes on: the events,
    the video and every staged folder (:meth:`stage_dir`: the costmaps) go to
    temporaries named for this process (:func:`lowlight_mm.fileio.owned_temp`,
    swept by a rerun after ``kill -9``), and :meth:`close` moves them into
    place, or, with ``discard=True`` (a failed run), removes them and leaves
    the previous files as they were. A run stopped by Ctrl-C or SIGTERM is not
    a failed one: what it wrote is moved into place.

    Args:
        jsonl (str, optional): Events, one JSON object a line.
        video (str, optional): Annotated video, ``.mp4`` (mp4v) or ``.avi`` (MJPG).
        fps (float): Its frame rate (the source's: :func:`source_rate`).
        sinks (list, optional): Objects with ``update(event, frame)`` and
            ``close()`` (and ``close(discard=True)`` for a failed run), called per event (costmaps:
            :class:`lowlight_mm.social.stream.CostmapWriter`, ROS 2); more can
            be added to :attr:`sinks` later.
    """

    def __init__(self, jsonl: Optional[str] = None, video: Optional[str] = None,
                 fps: float = 30.0, sinks: Optional[list] = None):
        self.jsonl_path, self.video_path, self.fps = jsonl, video, float(fps)
        self.sinks = list(sinks or [])
        self.video = None
        self.events = 0
        self._staged = []  # (temporary, destination, is a folder)
        self.jsonl = None
        self._video_tmp = self._stage(video) if video else None
        if jsonl:
            self.jsonl = open(self._stage(jsonl), 'w', encoding='utf-8')

    def _stage(self, path, directory=False):
        dest = osp.abspath(path)
        folder = osp.dirname(dest)
        tmp = owned_temp(folder, suffix='' if directory else osp.splitext(dest)[1],
                         directory=directory)
        self._staged.append((tmp, dest, directory))
        return tmp

    def stage_dir(self, folder: str) -> str:
        """A temporary folder whose files :meth:`close` moves into ``folder``.

        Files already in ``folder`` that the run does not write stay; those it
        writes are replaced one by one (each ``os.replace``), so a folder shared
        with other files is never emptied.
        """
        return self._stage(folder, directory=True)

    def _open_video(self, shape):
        import cv2
        h, w = shape[:2]
        fourcc = 'MJPG' if self.video_path.lower().endswith('.avi') else 'mp4v'
        video = cv2.VideoWriter(self._video_tmp, cv2.VideoWriter_fourcc(*fourcc), self.fps,
                                (w, h))
        if not video.isOpened():
            raise InputError(f'{self.video_path}: OpenCV cannot write a {fourcc} video there '
                             '(check the folder, and use .avi or .mp4)')
        return video

    def write(self, event: dict, frame: np.ndarray):
        """Write one event and its frame to every output."""
        if self.jsonl is not None:
            # One write per whole line: an interrupt falls between lines, never in one.
            self.jsonl.write(json.dumps(event) + '\n')
            self.jsonl.flush()
        if self.video_path:
            if self.video is None:
                self.video = self._open_video(frame.shape)
            self.video.write(draw_event(frame, event))
        for sink in self.sinks:
            sink.update(event, frame)
        self.events += 1

    def close(self, discard: bool = False):
        """Close every output and move it into place (idempotent).

        Args:
            discard (bool): the run failed: remove what it wrote instead, and
                leave every previous file at the output paths as it was.
        """
        wrote_video = self.video is not None
        try:
            if self.jsonl is not None:
                self.jsonl.close()
                self.jsonl = None
            if self.video is not None:
                self.video.release()
                self.video = None
            sinks, self.sinks = self.sinks, []
            for sink in sinks:
                # close() alone for a kept run: a sink need not know discard
                if discard:
                    sink.close(discard=True)
                else:
                    sink.close()
        except BaseException:
            discard = True
            raise
        finally:
            staged, self._staged = self._staged, []
            for tmp, dest, is_dir in staged:
                # a video no frame reached stays as it was (OpenCV never opened it)
                keep = not discard and (tmp != self._video_tmp or wrote_video)
                _settle(tmp, dest, is_dir, keep)


def _settle(tmp, dest, is_dir, keep):
    """Move a staged temporary into place (``keep``) or remove it."""
    if not keep:
        if is_dir:
            shutil.rmtree(tmp, ignore_errors=True)
        elif osp.exists(tmp):
            os.remove(tmp)
        return
    if not is_dir:
        os.replace(tmp, dest)
        return
    os.makedirs(dest, exist_ok=True)
    for name in sorted(os.listdir(tmp)):
        os.replace(osp.join(tmp, name), osp.join(dest, name))
    os.rmdir(tmp)
