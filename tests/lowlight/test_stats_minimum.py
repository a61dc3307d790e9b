"""The minimum of footage that stats/calibration accept.

Below it each case is refused with a StatsError (an InputError: one line,
exit 2 in the tools) naming the cause; before, a 2x2 frame raised an
IndexError from the edge quantile, a flat frame ended in 'math domain error'
and a 3x3 frame 'succeeded' far off its target.

The boundary of the pixel rule is worked by hand: a square float frame of
one tone (all its 5x5 local means in one intensity bin) of side s has
n = (s - 2)**2 interior pixels per channel, of which the edge mask keeps
those at or under the 0.9 quantile: floor(0.9 (n - 1)) + 1 without ties
(float noise), so 3 x 656 = 1968 samples for s = 29, under the 2000 a bin
needs, and 3 x 705 = 2115 for s = 30. (8-bit frames tie at the quantile
and keep a few more.)
"""
import numpy as np
import pytest

from lowlight_mm.lowlight import calibrate as cal
from lowlight_mm.lowlight import stats as st
from lowlight_mm.utils.cli import InputError


def _tone(side, rng, level=28.0, noise=2.0, float_=False):
    """A square of one tone (28 of 255: bin 3 of 32 holds 23.9-31.9) plus
    Gaussian noise of 2 levels; 8-bit, or float in [0, 1] (no ties)."""
    x = level + noise * rng.standard_normal((side, side, 3))
    if float_:
        return (x / 255).astype(np.float32)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def _cases():
    rng = np.random.default_rng(0)
    return {
        '2x2': ([rng.integers(0, 256, (2, 2, 3)).astype(np.uint8)], 'the frame is 2x2 pixels'),
        '2x40': ([_tone(40, rng)[:2]], 'the frame is 40x2 pixels'),
        'flat64': ([np.full((64, 64, 3), 30, np.uint8)], 'no texture: the std of channel'),
        'black64': ([np.zeros((64, 64, 3), np.uint8)] * 2, 'no texture: the std of channel'),
        'flat_green': ([np.dstack([_tone(64, rng)[..., 0], np.full((64, 64), 9, np.uint8),
                                   _tone(64, rng)[..., 2]])], r'channel\(s\) G is 0'),
        '3x3': ([rng.integers(0, 256, (3, 3, 3)).astype(np.uint8)], 'too few pixels'),
        '29x29': ([_tone(29, rng, float_=True)], 'holds 1968 flat samples'),
    }


CASES = _cases()


@pytest.mark.parametrize('case', sorted(CASES))
def test_image_stats_refuses_footage_below_the_minimum(case):
    frames, why = CASES[case]
    with pytest.raises(st.StatsError, match=why) as e:
        st.image_stats(frames, source='night/')
    assert isinstance(e.value, InputError)
    msg = str(e.value)
    assert msg.startswith('night/') and '\n' not in msg


def test_the_message_states_the_minimum():
    with pytest.raises(st.StatsError) as e:
        st.image_stats(CASES['3x3'][0], source='night/')
    assert 'under the 2000 an estimate needs' in str(e.value)
    assert 'at least 30x30 pixels of one tone' in str(e.value)
    with pytest.raises(st.StatsError, match='needs at least 3x3'):
        st.image_stats(CASES['2x2'][0])


def test_just_valid_footage_is_accepted():
    rng = np.random.default_rng(1)
    d = st.image_stats([_tone(30, rng, float_=True)])
    assert max(d['noise_curve']['count']) == 2115
    # the noise of 2 levels, estimated from its one bin
    sig = [v for v in d['noise_curve']['sigma'] if v is not None]
    assert len(sig) == 1 and sig[0] == pytest.approx(2 / 255, rel=0.15)
    # 8-bit as the tools read it
    st.image_stats([_tone(30, rng)])
    # two 29x29 frames pooled: 2 x 1968 samples, enough together
    d = st.image_stats([_tone(29, rng, float_=True), _tone(29, rng, float_=True)])
    assert max(d['noise_curve']['count']) == 2 * 1968
    # a 3x3 frame beside a large one is fine: the estimator reads its one pixel
    st.image_stats([_tone(40, rng), CASES['3x3'][0][0]])


def test_noise_level_curve_names_a_frame_too_small():
    rng = np.random.default_rng(2)
    with pytest.raises(st.StatsError, match='frame 1: the frame is 2x2 pixels'):
        st.noise_level_curve([_tone(40, rng), CASES['2x2'][0][0]])


def test_load_frames_names_the_file_too_small(tmp_path):
    import cv2
    cv2.imwrite(str(tmp_path / 'a.png'), CASES['2x2'][0][0])
    with pytest.raises(st.StatsError, match=r'a\.png: the frame is 2x2 pixels'):
        st.load_frames(str(tmp_path))


def test_calibrate_refuses_degenerate_targets_and_sources(tmp_path):
    import cv2
    rng = np.random.default_rng(3)
    sources = [_tone(40, rng, level=120, noise=20)]
    for case in ('2x2', 'flat64', '3x3'):
        frames, why = CASES[case]
        d = tmp_path / case  # the target as footage, read by target_stats
        d.mkdir()
        cv2.imwrite(str(d / 'a.png'), frames[0][..., ::-1])
        with pytest.raises(st.StatsError, match=why):
            cal.calibrate(str(d), sources, max_iter=1)
    with pytest.raises(st.StatsError, match='"std" must be 3 positive'):
        cal.calibrate(dict(mean=[0.1] * 3, std=[0.0] * 3), sources, max_iter=1)
    with pytest.raises(ValueError, match='source image 1 is 2x2 pixels'):
        cal.calibrate('arid', sources + CASES['2x2'][0], max_iter=1)
