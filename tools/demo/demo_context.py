"""What the demo's stages share: the tool runner and the models they use.

``run_demo.py`` holds the stages; this module holds

* :class:`ToolRunner`: runs one project tool as a subprocess, appends its
  output to the stage's log, and records the command for the report;
* :class:`DemoModels`: each role's config and checkpoint (``M_b``, ``M_a``,
  ``stgcn``): the model zoo's published ones, or those trained in the work dir.

``run_demo.py`` imports it as a sibling (the folder is on ``sys.path`` when
a script there runs).
"""
import glob
import os
import os.path as osp
import subprocess
import sys
import threading

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))

__all__ = ['ROOT', 'say', 'latest_checkpoint', 'ToolRunner', 'DemoModels']

_SAY = threading.Lock()


def say(text):
    """Print one whole line: stages running at once must not interleave."""
    with _SAY:
        sys.stdout.write(text + '\n')
        sys.stdout.flush()


def latest_checkpoint(work_dir):
    """The newest ``*.pth`` under ``work_dir`` (not a ``best*`` one if others exist).

    Args:
        work_dir (str): relative to the repository root.

    Returns:
        str | None: its path relative to the root, or None when there is none.
    """
    cks = glob.glob(osp.join(ROOT, work_dir, '*.pth'))
    cks = [c for c in cks if not osp.basename(c).startswith('best')] or cks
    if not cks:
        return None
    return osp.relpath(max(cks, key=lambda c: (osp.getmtime(c), c)), ROOT)


class ToolRunner:
    """Runs the project's tools for the stages, one log file a stage.

    Args:
        work_dir (str): the demo's work dir (``logs/<stage>.log`` inside).
        threads (int): OMP/MKL threads of every subprocess.
        dry_run (bool): print and record the commands, run nothing.
    """

    def __init__(self, work_dir, threads, dry_run=False):
        self.wd, self.dry_run = work_dir, dry_run
        self.py = sys.executable
        self.env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads),
                        PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
        self.commands = {}  # stage -> the command lines it ran, as the report shows them

    def run(self, stage, cmd):
        """Run ``cmd`` from the repository root, its output appended to the stage's log.

        Raises:
            RuntimeError: the command exited non-zero; the message holds the
                log's last 15 lines.
        """
        cmd = [str(c) for c in cmd]
        self.commands.setdefault(stage, []).append(' '.join(
            ['python' if c == self.py else c for c in cmd]))
        say(f'  {stage} + ' + ' '.join(cmd[1:]))
        if self.dry_run:
            return
        log = osp.join(self.wd, 'logs', f'{stage}.log')
        os.makedirs(osp.dirname(osp.join(ROOT, log)), exist_ok=True)
        with open(osp.join(ROOT, log), 'a') as f:
            f.write('+ ' + ' '.join(cmd) + '\n')
            f.flush()
            r = subprocess.run(cmd, cwd=ROOT, env=self.env, stdout=f, stderr=subprocess.STDOUT)
        if r.returncode != 0:
            tail = open(osp.join(ROOT, log)).read().splitlines()[-15:]
            raise RuntimeError(f'stage {stage}: {cmd[1]} exited {r.returncode}; log {log}:\n'
                               + '\n'.join(tail))

    def tool(self, stage, script, *args):
        """Run ``python <script> <args>`` for ``stage`` (see :meth:`run`)."""
        self.run(stage, [self.py, script, *args])


class DemoModels:
    """Each role's config and checkpoint: the model zoo's, or trained in the work dir.

    Args:
        work_dir (str): the demo's work dir (``pose/<M_b|M_a>`` and ``action``
            hold what a training run wrote).
        zoo (dict, optional): role -> ``dict(name, config, weights, sha256)``
            (``run_demo.zoo_models``); None when this run trains.
        pose_configs (dict): role -> the pose config a training run uses.
        action_config (str): the ST-GCN's config a training run uses.
    """

    def __init__(self, work_dir, zoo, pose_configs, action_config):
        self.wd, self.zoo = work_dir, zoo
        self._pose_configs, self._action_config = pose_configs, action_config

    def pose_config(self, model):
        return self.zoo[model]['config'] if self.zoo else self._pose_configs[model]

    def action_config(self):
        return self.zoo['stgcn']['config'] if self.zoo else self._action_config

    def pose_ckpt(self, model):
        if self.zoo:
            return self.zoo[model]['weights']
        work_dir = osp.join(self.wd, 'pose', model)
        ck = latest_checkpoint(work_dir)
        if ck is None:
            raise RuntimeError(f'no checkpoint of {model} in {work_dir}: run '
                               f'its train stage first')
        return ck

    def action_ckpt(self):
        if self.zoo:
            return self.zoo['stgcn']['weights']
        work_dir = osp.join(self.wd, 'action')
        ck = latest_checkpoint(work_dir)
        if ck is None:
            raise RuntimeError(f'no action checkpoint in {work_dir}: run train_action')
        return ck

    def describe(self):
        """role -> what the report says of each model: the zoo entry, or trained here."""
        if self.zoo:
            return {k: dict(v, source='model zoo') for k, v in self.zoo.items()}
        cfg = dict(M_b=self.pose_config('M_b'), M_a=self.pose_config('M_a'),
                   stgcn=self.action_config())
        return {k: dict(config=c, source='trained in this run') for k, c in cfg.items()}
