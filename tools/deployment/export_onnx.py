"""Export the network of a pose model or a person detector to ONNX for ``backend='onnxruntime'``.

Only the network is exported (backbone, neck, head forward): the lean path
(``lowlight_mm.apis.lean``) does the pre- and post-processing in numpy
around it, the same for every back-end. The graph has a dynamic batch axis
(and, for detectors, dynamic height and width). After writing, it runs ONNX
Runtime and torch on the same input and prints their largest difference.

``--int8`` writes the INT8 graph for ``--backend onnxruntime-int8``: ONNX
Runtime's static quantisation (QDQ; weights INT8 per channel, activations
UINT8), calibrated on toy-world images, day and night
(``lowlight_mm.apis.calibration``); a pose network is first rewritten,
with the same float outputs, so every convolution fits ONNX Runtime's INT8
kernel (``lowlight_mm.apis.int8_graph``). The difference is then measured on
those images. Example::

    python tools/deployment/export_onnx.py pose \\
        configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py pose.pth pose.onnx
    python tools/deployment/export_onnx.py det \\
        mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py rtmdet_tiny.pth det.onnx
    python tools/demo/video_actions.py clip.mp4 ... --backend onnxruntime \\
        --pose-onnx pose.onnx --det-onnx det.onnx
    python tools/deployment/export_onnx.py pose CONFIG CKPT pose_int8.onnx --int8

torch's TorchScript exporter is used (mmdeploy 1.3.1 predates torch 2.14;
docs/video_actions.md). Exit codes: 0 written, 2 bad input.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

from lowlight_mm.utils.cli import cli_main  # noqa: E402


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('kind', choices=('pose', 'det'), help='a top-down pose model or a detector')
    p.add_argument('config', help='its config (pkg:: names allowed)')
    p.add_argument('checkpoint', help='its weights')
    p.add_argument('out', help='the .onnx file to write')
    p.add_argument('--no-check', action='store_true', help='skip the onnxruntime comparison')
    p.add_argument('--int8', action='store_true',
                   help='write the INT8 (static QDQ) graph, calibrated on toy-world images')
    p.add_argument('--calib-images', type=int, default=32,
                   help='toy-world images to calibrate --int8 on (default 32)')
    args = p.parse_args(argv)
    if args.calib_images < 1:
        p.error(f'--calib-images must be >= 1, got {args.calib_images}')
    return args


@cli_main
def main(argv=None):
    args = parse_args(argv)
    from lowlight_mm.apis.export import export_network
    diff = export_network(args.kind, args.config, args.checkpoint, args.out,
                          check=not args.no_check, int8=args.int8,
                          calib_images=args.calib_images)
    what = (f'INT8, calibrated on {args.calib_images} toy-world images' if args.int8
            else 'float32')
    on = 'on the calibration inputs' if args.int8 else 'on a random input'
    print(f'export_onnx: wrote {args.out} ({what})' +
          ('' if args.no_check else f'; max |onnxruntime - torch| = {diff:.3g} {on}'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
