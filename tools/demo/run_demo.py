"""The whole paper in miniature, on the toy world, through the project's own tools.

Stages (each one a project tool, tools/train.py or tools/test.py, run as a
subprocess; this script only orchestrates, times and reports):

  world       make_toy_coco.py: the toy COCO val split (training is online)
  night       coco_to_night.py: its night twin; show_night_pairs.py: Fig. pairs
  train_mb    tools/train.py: M_b, day only
  train_ma    tools/train.py: M_a, day u synthetic night, same model and iterations
  pose_test   tools/test.py: each model on day val and night val in one run;
              pose_ap_bootstrap.py: the night gain with a paired bootstrap CI
  videos      make_toy_videos.py: well-lit (NTU-60 stand-in) and dark (ARID
              stand-in, its own sensor model) clips with boxes and labels
  extract_lit  extract_poses.py: M_b on the well-lit clips
  extract_dark extract_poses.py: M_b and M_a on the dark clips
  train_action tools/train.py: ST-GCN on M_b's well-lit poses; tools/test.py
              on other well-lit clips
  fig3        score_histogram.py on each model's dark-val scores
  table1      threshold_sweep.py: both models x none/otsu/gmm/wmm on dark val,
              the best on dark test
  fig4        compare_pipelines.py: confusions, paired bootstrap, McNemar
  test_action tools/test.py: the ST-GCN on other well-lit clips
  publish     publish_model.py + update_metafile.py (when the tools exist)
  report      <work-dir>/REPORT.md and report.json

By default the models are the model zoo's (configs/*/metafile.yml: published
checkpoints in checkpoints/, sha256-checked on load), and the training
stages and publish do not run. --train trains M_b, M_a and the ST-GCN from
scratch instead (the demo's 10-minute recipe; --recipe zoo: the zoo's).

    python tools/demo/run_demo.py                  # the zoo's models, no training
    python tools/demo/run_demo.py --train          # train everything, then the same
    python tools/demo/run_demo.py --train --skip-train   # reuse trained models
    python tools/demo/run_demo.py --stage table1   # rerun one stage

Up to --jobs stages run at once (default 2, one per core of the 2-core
machine it is sized for), each a chain of single-threaded subprocesses, in
the order NEEDS allows: the two pose models train side by side. Every step
is seeded and single-threaded, so the schedule does not change a number.
"""
import argparse
import glob
import os
import os.path as osp
import sys
import time
import traceback

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
sys.path.insert(0, ROOT)

from demo_context import DemoModels, ToolRunner, latest_checkpoint, say  # noqa: E402
from lowlight_mm.fileio import atomic_dump_json, atomic_write_text  # noqa: E402
from lowlight_mm.utils.cli import CLIError, cli_main  # noqa: E402
from lowlight_mm.utils.json_files import read_json  # noqa: E402
from lowlight_mm.utils.stage_runner import run_stages  # noqa: E402

STAGES = ('world', 'night', 'train_mb', 'train_ma', 'pose_test', 'videos', 'extract_lit',
          'extract_dark', 'train_action', 'test_action', 'fig3', 'table1', 'fig4', 'publish',
          'report')
# What each stage reads from earlier ones. A stage starts once those of its
# needs that this run includes have finished (a --stage rerun trusts the
# outputs already on disk).
NEEDS = dict(world=(), night=('world',), train_mb=(), train_ma=(),
             pose_test=('night', 'train_mb', 'train_ma'), videos=(),
             extract_lit=('videos', 'train_mb'),
             extract_dark=('videos', 'train_mb', 'train_ma'),
             train_action=('extract_lit',), test_action=('extract_lit', 'train_action'),
             fig3=('extract_dark',),
             table1=('extract_dark', 'train_action'), fig4=('table1',),
             publish=('pose_test', 'train_action'),
             report=tuple(s for s in STAGES if s != 'report'))
# Start order when several stages are ready: the two pose trainings first,
# side by side from the start (they are two thirds of the demo's CPU time),
# then the videos, so that M_b's chain (videos, well-lit poses, ST-GCN) and
# M_a's (world, pose test, dark poses) end close together.
PRIORITY = ('train_mb', 'train_ma', 'videos', 'world', 'night', 'extract_lit',
            'train_action', 'test_action', 'pose_test', 'extract_dark', 'fig3', 'table1',
            'fig4', 'publish', 'report')
TRAIN_STAGES = ('train_mb', 'train_ma', 'train_action')
MODELS = ('M_b', 'M_a')
# --train's pose configs: the demo's 10-minute recipe, or the zoo's (five
# times the iterations; M_a's night at the 'arid15' preset, docs/model_zoo.md).
RECIPES = dict(
    demo=dict(M_b='configs/pose/sikr_fastpose-r18w12_toy-online-128x96.py',
              M_a='configs/pose/sikr_fastpose-r18w12_toy-online-night-128x96.py'),
    zoo=dict(M_b='configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py',
             M_a='configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96.py'))
# The model zoo's entries the default run uses (names in configs/*/metafile.yml).
ZOO_MODELS = dict(M_b='sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96',
                  M_a='sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96',
                  stgcn='stgcn_toy5-lit-keypoint-2d')
MODEL_INDEX = 'model-index.yml'
POSE_TEST_CONFIG = 'configs/pose/sikr_fastpose-r18w12_toy-day-night-test-128x96.py'
ACTION_CONFIG = 'configs/action/stgcn_toy5-lit-keypoint-2d.py'
TOY_TRAINING_DATA = dict(M_b='Toy world, rendered on the fly, day (toy-world)',
                         M_a='Toy world, rendered on the fly, day and night (toy-world)')
ZOO_METAFILE_HEAD = '''Collections:
- Name: Toy world
  README: docs/demo.md
  Paper:
    Title: 'lowlight_mm demo: the paper in miniature on a procedural toy world'
    URL: docs/demo.md
Models: []
'''
DATA = 'data/toy_coco'
VIDEOS = 'data/toy_videos'

# Sizes of the miniature; --quick shrinks them for a smoke test.
SIZES = dict(num_val=200, lit_train=100, lit_val=40, dark_val=50, dark_test=80, frames=24,
             pose_iters=None)
QUICK = dict(num_val=20, lit_train=10, lit_val=5, dark_val=5, dark_test=5, frames=16,
             pose_iters=20)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog='\n'.join(__doc__.splitlines()[2:]))
    p.add_argument('--work-dir', default=None,
                   help='outputs go here (default work_dirs/demo, with --train '
                        'work_dirs/demo_train)')
    p.add_argument('--stage', nargs='+', choices=STAGES, help='run only these stages')
    p.add_argument('--train', action='store_true',
                   help='train M_b, M_a and the ST-GCN in this run instead of using the '
                        "model zoo's checkpoints")
    p.add_argument('--recipe', choices=sorted(RECIPES), default='demo',
                   help="with --train: the pose configs (demo: the 10-minute recipe; zoo: "
                        "the zoo's, five times the iterations)")
    p.add_argument('--skip-train', action='store_true',
                   help='with --train: reuse the models trained before in the work dir '
                        '(their stages are skipped when the checkpoints exist)')
    p.add_argument('--threads', type=int, default=1,
                   help='torch/OpenMP threads of every step (default 1: on a shared '
                        '2-core machine two threads per process are many times slower)')
    p.add_argument('--jobs', type=int, default=2,
                   help='stages run at once (default 2; 1 runs them one after another)')
    p.add_argument('--seed', type=int, default=None,
                   help="the training seed of M_b, M_a and the ST-GCN (randomness.seed); "
                        "default: their configs' own (0). The data do not change: the "
                        'spread over seeds is the spread over training runs')
    p.add_argument('--quick', action='store_true', help='a tiny smoke run (minutes)')
    p.add_argument('--dry-run', action='store_true', help='print the commands only')
    args = p.parse_args(argv)
    if not args.train and (args.skip_train or args.seed is not None or args.recipe != 'demo'):
        p.error('--skip-train, --seed and --recipe are about training: give --train too')
    if args.work_dir is None:
        args.work_dir = 'work_dirs/demo_train' if args.train else 'work_dirs/demo'
    return args


def zoo_models(index=None, names=None):
    """The model zoo's entries the default run uses, checked on disk.

    Args:
        index (str, optional): the ``model-index.yml`` (relative to the
            repository root; default :data:`MODEL_INDEX`).
        names (dict, optional): role -> entry name (default :data:`ZOO_MODELS`).

    Returns:
        dict: role -> ``dict(name, config, weights, sha256)``, paths relative
        to the repository root.
    """
    from lowlight_mm.evaluation.metafile import load_index
    index, names = index or MODEL_INDEX, names or ZOO_MODELS
    entries = {m['Name']: (rel, m) for rel, data in load_index(osp.join(ROOT, index))
               for m in data.get('Models') or []}
    out = {}
    for role, name in names.items():
        if name not in entries:
            raise CLIError(f'{index}: the model zoo has no entry {name!r} ({role}); '
                           'run with --train to train one')
        rel, m = entries[name]
        w = m.get('Weights')
        if not w or '://' in w or not osp.isfile(osp.join(ROOT, w)):
            raise CLIError(f'{rel}: {name}: its weights {w!r} are not in this checkout; '
                           'run with --train to train the models instead')
        out[role] = dict(name=name, config=m['Config'], weights=w, sha256=m['Weights SHA256'])
    return out


class Demo:
    """The stages: each a method of the stage's name, running project tools.

    ``self.tools`` runs them (:class:`demo_context.ToolRunner`), ``self.models``
    says which config and checkpoint each role uses
    (:class:`demo_context.DemoModels`).
    """

    def __init__(self, args):
        self.args = args
        self.wd = args.work_dir
        self.sizes = dict(QUICK if args.quick else SIZES)
        self.tools = ToolRunner(self.wd, args.threads, args.dry_run)
        self.models = DemoModels(self.wd, None if args.train else zoo_models(),
                                 RECIPES[args.recipe], ACTION_CONFIG)
        self.timings = {}
        # The default data live where the configs look; a --quick run keeps
        # its own under the work dir.
        self.data = osp.join(self.wd, 'data', 'toy_coco') if args.quick else DATA
        self.videos_root = osp.join(self.wd, 'data', 'toy_videos') if args.quick else VIDEOS

    # -- helpers ------------------------------------------------------------
    def p(self, *parts):
        return osp.join(self.wd, *parts)

    def tool(self, stage, script, *args):
        self.tools.tool(stage, script, *args)

    def pose_config(self, model):
        return self.models.pose_config(model)

    def pose_ckpt(self, model):
        return self.models.pose_ckpt(model)

    def action_config(self):
        return self.models.action_config()

    def action_ckpt(self):
        return self.models.action_ckpt()

    def poses(self, set_name, model):
        return self.p('poses', f'{set_name}_{model}.pkl')

    # -- stages -------------------------------------------------------------
    def world(self):
        self.tool('world', 'tools/dataset_converters/make_toy_coco.py', '--out', self.data,
                  '--num-train', 1, '--num-val', self.sizes['num_val'], '--seed', 0, '--force')

    def night(self):
        self.tool('night', 'tools/dataset_converters/coco_to_night.py',
                  '--ann', f'{self.data}/annotations/toy_val.json',
                  '--img-dir', f'{self.data}/images/val',
                  '--out-img-dir', f'{self.data}/images/val_night',
                  '--out-ann', f'{self.data}/annotations/toy_val_night.json', '--seed', 0,
                  '--resume')
        self.tool('night', 'tools/analysis/show_night_pairs.py',
                  '--ann', f'{self.data}/annotations/toy_val.json', '--img-dir', f'{self.data}/images/val',
                  '--night-img-dir', f'{self.data}/images/val_night', '--num', 6, '--cols', 3,
                  '--out', self.p('figures', 'night_pairs.png'))

    def seed_options(self):
        """``randomness.seed=N`` for a training run under ``--seed``, else nothing."""
        return [] if self.args.seed is None else [f'randomness.seed={self.args.seed}']

    def _train_pose(self, model):
        opts = self.seed_options()
        if self.sizes['pose_iters']:
            n = self.sizes['pose_iters']
            # The online set keeps its full length: the loop stops at n
            # iterations, and a sample depends on its index alone.
            opts += [f'train_cfg.max_iters={n}', f'train_cfg.val_interval={n}',
                     f'default_hooks.checkpoint.interval={n}']
        opts = ['--cfg-options', *opts] if opts else []
        self.tool('train_mb' if model == 'M_b' else 'train_ma', 'tools/train.py',
                  self.pose_config(model),
                  '--work-dir', self.p('pose', model), '--no-validate', *opts)

    def train_mb(self):
        self._train_pose('M_b')

    def train_ma(self):
        self._train_pose('M_a')

    def pose_test(self):
        for m in MODELS:
            d = self.p('pose', m, 'test')
            self.tool('pose_test', 'tools/test.py', POSE_TEST_CONFIG, self.pose_ckpt(m),
                      '--work-dir', d, '--out', osp.join(d, 'metrics.json'),
                      '--cfg-options', f'test_evaluator.0.outfile_prefix={d}/scores/day',
                      f'test_evaluator.1.outfile_prefix={d}/scores/night',
                      f'test_dataloader.dataset.data_root={self.data}/',
                      f'test_dataloader.dataset.bbox_file={self.data}/annotations/toy_val_dets.json',
                      f'test_evaluator.0.ann_file={self.data}/annotations/toy_val.json',
                      f'test_evaluator.1.ann_file={self.data}/annotations/toy_val.json')
        for dom in ('night', 'day'):
            self.tool('pose_test', 'tools/analysis/pose_ap_bootstrap.py',
                      '--ann', f'{self.data}/annotations/toy_val.json',
                      self.p('pose', 'M_b', 'test', 'scores', f'{dom}.keypoints.json'),
                      self.p('pose', 'M_a', 'test', 'scores', f'{dom}.keypoints.json'),
                      '--names', 'M_b', 'M_a', '--seed', 0,
                      '--out', self.p('pose', f'{dom}_gain.json'))

    def videos(self):
        s = self.sizes
        self.tool('videos', 'tools/dataset_converters/make_toy_videos.py', '--out', self.videos_root,
                  '--lit-train', s['lit_train'], '--lit-val', s['lit_val'],
                  '--dark-val', s['dark_val'], '--dark-test', s['dark_test'],
                  '--frames', s['frames'], '--seed', 0)

    def extract_lit(self):
        # lit_train is the ST-GCN's training data: a zoo run trains nothing.
        sets = ('lit_val',) if self.models.zoo else ('lit_train', 'lit_val')
        self._extract('extract_lit', [('M_b', s) for s in sets])

    def extract_dark(self):
        self._extract('extract_dark', [('M_b', 'dark_val'), ('M_b', 'dark_test'),
                                       ('M_a', 'dark_val'), ('M_a', 'dark_test')])

    def _extract(self, stage, jobs):
        for m, s in jobs:
            self.tool(stage, 'tools/dataset_converters/extract_poses.py',
                      f'{self.videos_root}/{s}/videos', '--boxes', f'{self.videos_root}/{s}/boxes.json',
                      '--labels', f'{self.videos_root}/{s}/labels.json',
                      '--pose-config', self.pose_config(m), '--pose-checkpoint', self.pose_ckpt(m),
                      '--split-name', s, '--out', self.poses(s, m), '--no-progress')

    def train_action(self):
        opts = ['--cfg-options',
                f'train_dataloader.dataset.dataset.ann_file={self.poses("lit_train", "M_b")}',
                f'val_dataloader.dataset.ann_file={self.poses("lit_val", "M_b")}',
                f'test_dataloader.dataset.ann_file={self.poses("lit_val", "M_b")}',
                *self.seed_options()]
        self.tool('train_action', 'tools/train.py', ACTION_CONFIG,
                  '--work-dir', self.p('action'), '--no-validate', *opts)

    def test_action(self):
        d = self.p('action', 'test_lit')
        self.tool('test_action', 'tools/test.py', self.action_config(), self.action_ckpt(),
                  '--work-dir', d, '--out', osp.join(d, 'metrics.json'),
                  '--cfg-options', f'test_dataloader.dataset.ann_file={self.poses("lit_val", "M_b")}')

    def fig3(self):
        for m in MODELS:
            # A log count axis: most dark scores sit near 0, and on a linear one the
            # rest of the distribution, where the thresholds act, is invisible.
            self.tool('fig3', 'tools/analysis/score_histogram.py', self.poses('dark_val', m),
                      '--log', '--out', self.p('figures', f'fig3_{m}.png'))

    def table1(self):
        args = []
        for m in MODELS:
            args += ['--model', m, self.poses('dark_val', m) + ':dark_val',
                     self.poses('dark_test', m) + ':dark_test']
        self.tool('table1', 'tools/analysis/threshold_sweep.py', *args,
                  '--config', self.action_config(), '--checkpoint', self.action_ckpt(),
                  '--methods', 'none', 'otsu', 'gmm', 'wmm', '--out-dir', self.p('table1'),
                  '--no-progress')

    def fig4(self):
        self.tool('fig4', 'tools/analysis/compare_pipelines.py',
                  self.p('table1', 'M_b_test_preds.pkl'), self.p('table1', 'M_a_test_preds.pkl'),
                  '--names', 'M_b', 'M_a', '--out-dir', self.p('compare'))

    def publish(self):
        """The model-zoo path on the toy models: publish, metafile entry, table.

        Everything goes under ``<work-dir>/zoo``; the repository's metafiles and
        README are left alone (a demo run must not edit the checkout).
        """
        zoo = self.p('zoo')
        published = {}
        for m in MODELS:
            self.tool('publish', 'tools/model_converters/publish_model.py', self.pose_ckpt(m),
                      self.p('zoo', f'toy_{m}'))
            published[m] = self._published(f'toy_{m}')
        self.tool('publish', 'tools/model_converters/publish_model.py', self.action_ckpt(),
                  self.p('zoo', 'toy_stgcn'))
        published['stgcn'] = self._published('toy_stgcn')
        if self.args.dry_run:
            return
        os.makedirs(osp.join(ROOT, zoo), exist_ok=True)
        metafile = osp.join(zoo, 'metafile.yml')
        atomic_write_text(osp.join(ROOT, metafile), ZOO_METAFILE_HEAD)
        atomic_write_text(osp.join(ROOT, zoo, 'model-index.yml'), 'Import:\n- metafile.yml\n')
        atomic_write_text(osp.join(ROOT, zoo, 'README.md'),
                          '# Toy-world models of this demo run\n\n<!-- model-zoo:start -->\n'
                          '<!-- model-zoo:end -->\n')
        for m in MODELS:
            d = self.p('pose', m, 'test')
            self.tool('publish', 'tools/misc/update_metafile.py', metafile,
                      '--config', self.pose_config(m), '--name', f'toy_{m}',
                      '--metrics', osp.join(d, 'metrics.json'),
                      '--dataset', 'coco=Toy world val (toy-world)',
                      '--dataset', 'coco-night=Toy world val, night twin (toy-world)',
                      '--training-data', TOY_TRAINING_DATA[m], '--collection', 'Toy world',
                      '--checkpoint', published[m])
        d = self.p('action', 'test_lit')
        self.tool('publish', 'tools/misc/update_metafile.py', metafile,
                  '--config', ACTION_CONFIG, '--name', 'toy_stgcn',
                  '--metrics', osp.join(d, 'metrics.json'),
                  '--training-data', "Toy action videos, well lit, M_b's poses (toy-world)",
                  '--collection', 'Toy world', '--checkpoint', published['stgcn'])
        self.tool('publish', 'tools/misc/update_metafile.py', '--render',
                  '--index', osp.join(zoo, 'model-index.yml'),
                  '--readme', osp.join(zoo, 'README.md'),
                  '--zoo-doc', osp.join(zoo, 'model_zoo.md'))

    def _published(self, prefix):
        if self.args.dry_run:
            return self.p('zoo', f'{prefix}_YYYYMMDD-sha8.pth')
        found = sorted(glob.glob(osp.join(ROOT, self.p('zoo', f'{prefix}_*-*.pth'))),
                       key=osp.getmtime)
        if not found:
            raise RuntimeError(f'publish_model.py wrote no {prefix}_<date>-<sha8>.pth')
        return osp.relpath(found[-1], ROOT)

    def report(self):
        from lowlight_mm.evaluation.demo_report import summary_lines, write_report
        figs = dict(night_pairs='figures/night_pairs.png', fig3_M_b='figures/fig3_M_b.png',
                    fig3_M_a='figures/fig3_M_a.png', fig4='compare/confusion.png')
        figs = {k: v for k, v in figs.items() if osp.isfile(osp.join(ROOT, self.wd, v))}
        meta = dict(timings=self.timings, commands=self.tools.commands,
                    threads=self.args.threads, jobs=self.args.jobs, seed=self.args.seed,
                    models=self.models.describe(),
                    load=getattr(self, 'load', None), figures=figs, sizes=self.sizes)
        if self.args.dry_run:
            return
        doc = write_report(osp.join(ROOT, self.wd), meta)
        print('\n== lowlight_mm demo: the paper in miniature ==')
        for line in summary_lines(doc):
            print('  ' + line)
        print(f'  report: {self.p("REPORT.md")}, {self.p("report.json")}')


STAGE_DOC = {
    'world': 'toy COCO val split', 'night': 'night twin + day/night pairs',
    'train_mb': 'train M_b (day)', 'train_ma': 'train M_a (day u night)',
    'pose_test': 'pose AP day+night, night gain CI', 'videos': 'toy action videos',
    'extract_lit': "M_b's poses, well-lit clips",
    'extract_dark': "M_b's and M_a's poses, dark clips", 'train_action': 'ST-GCN on M_b well-lit poses',
    'test_action': 'ST-GCN top-1 on well-lit val clips',
    'fig3': 'Fig. 3 score histograms', 'table1': 'Table 1 threshold sweep',
    'fig4': 'Fig. 4 + significance', 'publish': 'publish toy models', 'report': 'report'}


def selected_stages(args, demo=None):
    """The stages to run, in order, after --stage and --skip-train.

    Args:
        args (argparse.Namespace): the parsed arguments.
        demo (Demo, optional): to look for existing checkpoints.

    Returns:
        list[str]: stage names.
    """
    stages = list(args.stage) if args.stage else list(STAGES)
    stages = [s for s in STAGES if s in stages]
    if not args.train:  # the zoo's models: nothing to train or publish
        stages = [s for s in stages if s not in TRAIN_STAGES + ('publish',)]
    if args.skip_train and demo is not None:
        have = dict(train_mb=latest_checkpoint(demo.p('pose', 'M_b')),
                    train_ma=latest_checkpoint(demo.p('pose', 'M_a')),
                    train_action=latest_checkpoint(demo.p('action')))
        missing = [s for s in TRAIN_STAGES if s in stages and not have[s]]
        if missing:
            raise CLIError(f'--skip-train: no checkpoint for {", ".join(missing)} under '
                           f'{demo.wd}; run without --skip-train first')
        stages = [s for s in stages if s not in TRAIN_STAGES]
    return stages


class StageBook:
    """What the run keeps of its stages: start and end lines, ``stages.json``.

    ``stages.json`` (timings, commands, load averages) is rewritten after
    every stage, so that a ``--stage`` rerun reports the whole pipeline's
    timings, not only its own.
    """

    def __init__(self, demo, stages, jobs):
        self.demo, self.stages, self.jobs = demo, stages, jobs
        self.args = demo.args
        self.path = osp.join(ROOT, demo.p('stages.json'))
        self.t0 = time.perf_counter()
        self.started = 0
        if osp.isfile(self.path) and not self.args.dry_run:
            saved = read_json(self.path)
            demo.timings = saved.get('timings', {})
            demo.tools.commands = saved.get('commands', {})
            demo.load_start = saved.get('load_start')
        self.load0 = os.getloadavg()
        if stages[0] == 'world' or getattr(demo, 'load_start', None) is None:
            demo.load_start = self.load0  # the load when the whole pipeline began

    def save(self):
        if self.args.dry_run:
            return
        d = self.demo
        atomic_dump_json(dict(timings=d.timings, commands=d.tools.commands,
                              load_average=os.getloadavg(), load_start=d.load_start,
                              threads=self.args.threads, jobs=self.jobs),
                         self.path, indent=2)

    def start(self, s):
        self.started += 1
        say(f'[{self.started}/{len(self.stages)}] {s}: {STAGE_DOC[s]}')
        self.demo.tools.commands[s] = []
        if s == 'report':  # the report tells the run's wall time and load
            wall = time.perf_counter() - self.t0
            self.demo.timings['_total_this_run'] = wall
            if not self.args.stage:  # a whole run: its wall time is the demo's
                self.demo.timings['_wall'] = wall
            self.demo.load = (self.demo.load_start, os.getloadavg())
            self.save()

    def done(self, s, seconds):
        if s != 'report':
            self.demo.timings[s] = seconds
            self.save()
        say(f'    {s} done in {seconds:.0f}s')


def failure_text(stage, error):
    """A failed stage's message: a tool's log tail, or the whole traceback of a defect."""
    if isinstance(error, RuntimeError):  # a tool exited non-zero: its log tail says why
        return str(error)
    return f'stage {stage}:\n' + ''.join(traceback.format_exception(error))


@cli_main
def main(argv=None):
    args = parse_args(argv)
    if args.jobs < 1:
        raise CLIError(f'--jobs must be >= 1, got {args.jobs}')
    demo = Demo(args)
    stages = selected_stages(args, demo)
    jobs = 1 if args.dry_run else args.jobs
    book = StageBook(demo, stages, jobs)
    print(f'lowlight_mm demo: {len(stages)} stage(s), {jobs} at once, {args.threads} '
          f'thread(s) each, load average {book.load0[0]:.1f} on {os.cpu_count()} cores')
    failures = run_stages(stages, NEEDS, lambda s: getattr(demo, s)(), jobs=jobs,
                          priority=PRIORITY, on_start=book.start, on_done=book.done)
    for s, e in failures:
        print(f'demo: error: {failure_text(s, e)}', file=sys.stderr)
    if failures:
        return 1
    print(f'demo: {len(stages)} stage(s) in {time.perf_counter() - book.t0:.0f}s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
