"""apis/video_job.py at package level: the stop signals, the output checks and the ROS 2
sink's discard (the run itself: tests/tools/test_video_actions.py)."""
import os
import signal
import threading
from types import SimpleNamespace

import pytest

from lowlight_mm.apis.video_job import Ros2Output, StopSignals, check_outputs
from lowlight_mm.utils.cli import CLIError


def test_a_signal_inside_hold_waits_for_the_block_end():
    stop = StopSignals()
    done = []
    with stop.installed():
        assert signal.getsignal(signal.SIGTERM) == stop.handler
        with pytest.raises(KeyboardInterrupt):
            with stop.hold():
                os.kill(os.getpid(), signal.SIGTERM)
                done.append('written')   # the block finishes first
        assert done == ['written'] and not stop.pending
        with stop.hold(then_stop=False):  # the outputs' move into place: kept, not raised
            os.kill(os.getpid(), signal.SIGINT)
        assert stop.pending
        stop.pending = False
        with pytest.raises(KeyboardInterrupt):  # outside hold: at once
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGTERM) != stop.handler  # the old handlers back


def test_installed_off_the_main_thread_sets_nothing():
    got = []
    t = threading.Thread(target=lambda: got.append(StopSignals().installed().__enter__()))
    t.start()
    t.join()
    assert got == [None]


def _outputs(**kw):
    base = dict(ros2_bag=None, out_jsonl=None, out_video=None, costmap=None)
    return SimpleNamespace(**{**base, **kw})


def test_check_outputs(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(CLIError, match='a rosbag2 folder must not exist yet'):
        check_outputs(_outputs(ros2_bag=str(tmp_path / 'bag')))
    (tmp_path / 'afile').write_text('x')
    with pytest.raises(CLIError, match=r'^--costmap \S+: cannot write there'):
        check_outputs(_outputs(costmap=str(tmp_path / 'afile' / 'cm')))
    check_outputs(_outputs(out_jsonl=str(tmp_path / 'new' / 'e.jsonl')))


def test_ros2_output_discarded_leaves_no_bag_and_kept_one_is_there(tmp_path):
    args = SimpleNamespace(camera=[320, 320, 160, 120, 1.2, 0.3], grid=[0, -4, 8, 8, 0.05],
                           ros2_publish=False, ros2_topic='/social_costmap', ros2_domain=0,
                           ros2_loopback=True, ros2_frame_id='map', costmap_every=1)
    event = dict(frame=0, time=0.0, tracks=[dict(
        id=1, bbox=[100, 60, 180, 230], keypoints=[[140, 70 + 9 * j] for j in range(17)],
        scores=[0.9] * 17, action=None, action_prob=None, velocity=[0.0, 0.0])])
    for discard, name in ((True, 'a.mcap'), (False, 'b.mcap')):
        out = Ros2Output(SimpleNamespace(**vars(args), ros2_bag=str(tmp_path / name)))
        out.update(event, None)
        out.close(discard=discard)
        assert (tmp_path / name).exists() is not discard
