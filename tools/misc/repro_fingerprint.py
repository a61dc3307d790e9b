"""Fingerprint what the demo's numbers are made of, to compare two machines.

Run it on both machines and diff the JSON: the first line that differs names
the cause of different demo numbers.

* ``versions``: the libraries that touch the pixels or the weights;
* ``cpu``: the CPU model and the instruction set torch dispatches to
  (``ATEN_CPU_CAPABILITY`` and oneDNN's ``ONEDNN_MAX_CPU_ISA`` lower it);
* ``toy_images``, ``night_twins``, ``toy_clip``: sha256 of the toy world's
  first images, their night twins at ``--preset`` and one toy video clip:
  the training and test data (a different opencv renders other pixels);
* ``train_steps``: sha256 of the weights after ``--steps`` AdamW steps of
  ``--config``'s model on one seeded batch, one thread: the same libraries on
  another instruction set give other weights from the first steps, and a
  training run carries that into its numbers. (The zoo demo trains
  nothing; compare its ``report.json``, timings aside, for inference.)

docs/demo.md ("Why another machine's numbers differ") has what this host
gave, and under a lowered instruction set.

Example::

    python tools/misc/repro_fingerprint.py --out work_dirs/fingerprint.json

Exit status: 0 on success, 2 on bad input.
"""
import argparse
import json
import os.path as osp
import sys

from lowlight_mm.utils.cli import EXIT_OK, CLIError, cli_main

DEFAULT_CONFIG = 'configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py'


def build_parser():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--config', default=DEFAULT_CONFIG,
                   help='pose config whose model takes the training steps')
    p.add_argument('--steps', type=int, default=3, help='AdamW steps (0: none)')
    p.add_argument('--images', type=int, default=20, help='toy images hashed')
    p.add_argument('--preset', default='arid15', help='ISP preset of the night twins')
    p.add_argument('--out', default=None, help='also write the JSON here')
    return p


@cli_main
def main(argv=None):
    """Run the tool; returns the exit status (0 ok, 2 bad input)."""
    args = build_parser().parse_args(argv)
    if not osp.isfile(args.config):
        raise CLIError(f'{args.config}: no such file or folder')
    if args.steps < 0 or args.images < 1:
        raise CLIError('--steps must be >= 0 and --images >= 1')
    from lowlight_mm.evaluation.repro import fingerprint
    doc = fingerprint(args.config, args.steps, args.images, args.preset)
    text = json.dumps(doc, indent=1)
    print(text)
    if args.out:
        from lowlight_mm.fileio import atomic_write_text
        atomic_write_text(args.out, text + '\n')
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
