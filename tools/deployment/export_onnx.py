"""Export the network of a pose model or a person detector to ONNX for ``backend='onnxruntime'``.

Only the network is exported (backbone, neck, head forward): the lean path
(``lowlight_mm.apis.lean``) does the pre- and post-processing in numpy
around it, the same for both back-ends. The graph has a dynamic batch axis
(and, for detectors, dynamic height and width). After writing, it runs ONNX
Runtime and torch on one random input and prints their largest difference.
Example::

    python tools/deployment/export_onnx.py pose \\
        configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py pose.pth pose.onnx
    python tools/deployment/export_onnx.py det \\
        mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py rtmdet_tiny.pth det.onnx
    python tools/demo/video_actions.py clip.mp4 ... --backend onnxruntime \\
        --pose-onnx pose.onnx --det-onnx det.onnx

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
    return p.parse_args(argv)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    from lowlight_mm.apis.lean import export_network
    diff = export_network(args.kind, args.config, args.checkpoint, args.out,
                          check=not args.no_check)
    print(f'export_onnx: wrote {args.out}' +
          ('' if args.no_check else f'; max |onnxruntime - torch| = {diff:.3g}'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
