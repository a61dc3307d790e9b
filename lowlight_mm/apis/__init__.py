"""lowlight_mm.apis: Python entry points for inference on videos.

* :mod:`.inference`: frames from videos, folders, cameras or arrays; any mmdet
  person detector and any top-down MMPose model, persons batched.
* :mod:`.boxes`: precomputed person boxes (the ``--boxes`` JSON).
* :mod:`.extract`: videos to pose files, resumably (``extract_poses.py``, whose
  run is :mod:`.extract_job`), with :mod:`.extract_inputs` (which videos, their
  labels), :mod:`.fingerprint` and :mod:`.alphapose_writer` (the per-video
  results records).
* :mod:`.stream`: online recognition (:class:`ActionStream`), frames to actions,
  with the recogniser :class:`~.action_model.ActionModel`.
* :mod:`.lean` and :mod:`.backends`: the numpy pre/post-processing path and
  its torch / ONNX Runtime back-ends.

Submodules are imported on first use, so ``import lowlight_mm.apis`` stays cheap;
torch, mmdet and mmpose are imported only when a model is built.
"""
from ..utils.import_hooks import lazy_exports

_EXPORTS = {
    'iter_frames': 'inference', 'Frame': 'inference', 'FrameSourceError': 'inference',
    'PersonDetector': 'inference', 'BatchTopdownPose': 'inference',
    'PosePrediction': 'inference',
    'BoxTable': 'boxes', 'read_boxes': 'boxes', 'BoxesInputError': 'boxes',
    'VideoInput': 'extract_inputs', 'PoseExtractor': 'extract', 'run_extraction': 'extract',
    'find_inputs': 'extract_inputs', 'read_video_list': 'extract_inputs',
    'read_labels': 'extract_inputs',
    'ActionStream': 'stream', 'StreamSession': 'stream', 'ActionModel': 'action_model',
    'LeanDetector': 'lean', 'LeanTopdownPose': 'lean', 'export_onnx': 'backends',
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_exports(__name__, _EXPORTS)
