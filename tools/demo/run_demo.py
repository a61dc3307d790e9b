"""The main job on the embedded default data: render the toy world, train a
pose model on it through tools/train.py, test it through tools/test.py, and
print the AP and where the checkpoint, logs and metrics are.
"""
import argparse
import glob
import json
import os.path as osp
import subprocess
import sys
import time

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
DEFAULT_CONFIG = 'configs/pose/sikr_fastpose-r18_toy-128x96.py'


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=DEFAULT_CONFIG, help='toy pose config')
    parser.add_argument('--data', default='data/toy_coco', help='toy world root')
    parser.add_argument('--work-dir', default='work_dirs/demo', help='outputs go here')
    parser.add_argument('--seed', type=int, default=0, help='toy world seed')
    return parser.parse_args(argv)


def run(cmd):
    print('+', ' '.join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)


def main(argv=None):
    args = parse_args(argv)
    py = sys.executable
    t0 = time.perf_counter()
    run([py, 'tools/dataset_converters/make_toy_coco.py', '--out', args.data,
         '--seed', str(args.seed)])
    data_opt = ['--cfg-options', f'train_dataloader.dataset.data_root={args.data}/',
                f'val_dataloader.dataset.data_root={args.data}/',
                f'val_dataloader.dataset.bbox_file={args.data}/annotations/toy_val_dets.json',
                f'test_dataloader.dataset.data_root={args.data}/',
                f'test_dataloader.dataset.bbox_file={args.data}/annotations/toy_val_dets.json',
                f'val_evaluator.ann_file={args.data}/annotations/toy_val.json',
                f'test_evaluator.ann_file={args.data}/annotations/toy_val.json']
    run([py, 'tools/train.py', args.config, '--work-dir', args.work_dir, '--no-validate']
        + data_opt)
    t_train = time.perf_counter() - t0
    ckpts = sorted(glob.glob(osp.join(ROOT, args.work_dir, 'epoch_*.pth')),
                   key=lambda p: int(p.rsplit('_', 1)[1].split('.')[0]))
    if not ckpts:
        print(f'error: training wrote no checkpoint in {args.work_dir}', file=sys.stderr)
        return 1
    metrics = osp.join(args.work_dir, 'metrics.json')
    run([py, 'tools/test.py', args.config, ckpts[-1], '--work-dir', args.work_dir,
         '--out', metrics] + data_opt)
    result = json.load(open(osp.join(ROOT, metrics)))
    ap = result.get('coco/AP')
    print('\n== lowlight_mm demo ==')
    print(f'config      {args.config}')
    print(f'AP          {ap:.3f}  (toy world val, CocoMetric, detected boxes)')
    print(f'checkpoint  {osp.relpath(ckpts[-1], ROOT)}')
    print(f'logs        {args.work_dir}/<timestamp>/')
    print(f'metrics     {metrics}')
    print(f'wall time   {time.perf_counter() - t0:.0f}s (train {t_train:.0f}s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
