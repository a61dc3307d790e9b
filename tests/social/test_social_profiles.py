"""Action -> profile: defaults, fallbacks, the blend toward 'unknown', config use."""
import dataclasses

import pytest

from lowlight_mm.social.profiles import (DEFAULT_PROFILES, ActionProfiles, ProxemicProfile)
from lowlight_mm.utils.cli import InputError

ARID5 = ('drink', 'jump', 'pickup', 'sit down', 'stand up')


def _vals(p):
    return dataclasses.astuple(p)


def test_defaults_cover_arid5_and_fallbacks_and_are_ordered():
    assert set(ARID5) | {'moving', 'static', 'unknown'} == set(DEFAULT_PROFILES)
    prof = ActionProfiles().profiles

    def size(k):
        p = prof[k]
        return p.amplitude * (p.front + p.rear) * p.side

    assert size('jump') == max(size(k) for k in prof)          # dynamic and wide
    for small in ('drink', 'sit down'):                         # static and small
        assert size(small) == min(size(k) for k in prof)
    for k in ('pickup', 'stand up'):                            # transitional: in between
        assert size('drink') < size(k) < size('jump')
    assert size('unknown') > size('drink')


def test_blend_law_linear_in_p_toward_unknown():
    ap = ActionProfiles(confidence=0.6)
    drink, unknown = ap.profiles['drink'], ap.profiles['unknown']
    assert ap.resolve('drink', 0.6) == drink
    assert ap.resolve('drink', 0.95) == drink
    assert ap.resolve('drink', 0.0) == unknown
    half = ap.resolve('drink', 0.3)                             # w = 0.3 / 0.6 = 0.5
    for got, a, b in zip(_vals(half), _vals(drink), _vals(unknown)):
        assert got == pytest.approx(0.5 * a + 0.5 * b)
    quarter = ap.resolve('drink', 0.15)                         # w = 0.25
    assert quarter.front == pytest.approx(0.25 * drink.front + 0.75 * unknown.front)
    # never toward the smallest: an unsure 'drink' is at least as big as 'drink'
    for p in (0.0, 0.1, 0.3, 0.5):
        assert all(x >= y for x, y in zip(_vals(ap.resolve('drink', p)), _vals(drink)))
    # and an unsure 'jump' never grows past 'jump' nor shrinks below 'unknown' on width
    j = ap.resolve('jump', 0.2)
    assert unknown.side <= j.side <= ap.profiles['jump'].side
    assert ap.resolve('drink', None) == drink                   # a label without a prob


def test_resolution_of_missing_and_unlisted_actions():
    ap = ActionProfiles()
    assert ap.resolve(None, None) == ap.profiles['unknown']
    assert ap.resolve('wave', 1.0, speed=0.5) == ap.profiles['moving']
    assert ap.resolve('wave', 1.0, speed=0.05) == ap.profiles['static']
    with pytest.raises(InputError, match='probability'):
        ap.resolve('drink', 1.5)


def test_unknown_action_without_fallback_is_an_error():
    table = {k: DEFAULT_PROFILES[k] for k in ARID5}
    ap = ActionProfiles(table)
    assert ap.resolve('jump', 0.9).amplitude == DEFAULT_PROFILES['jump']['amplitude']
    with pytest.raises(InputError, match="'wave' has no profile.*'static' fallback") as e:
        ap.resolve('wave', 0.9)
    assert '\n' not in str(e.value)
    with pytest.raises(InputError, match="'unknown' fallback"):
        ap.resolve(None)
    with pytest.raises(InputError, match="'unknown' fallback"):
        ap.resolve('jump', 0.1)                                 # blending needs 'unknown'


def test_profiles_from_an_mmengine_config(tmp_path):
    from mmengine.config import Config
    cfg_file = tmp_path / 'social.py'
    sit = DEFAULT_PROFILES['sit down']
    cfg_file.write_text(
        "social_profiles = dict(profiles={'jump': dict(amplitude=250, front=1.5, rear=1.5, "
        f"side=1.5, factor=5, lethal_radius=0.5), 'sit down': {sit!r}}}, confidence=0.5)\n")
    cfg = Config.fromfile(str(cfg_file))
    ap = ActionProfiles.from_config(cfg.social_profiles)
    assert ap.confidence == 0.5
    assert ap.profiles['jump'] == ProxemicProfile(250, 1.5, 1.5, 1.5, 5, 0.5)
    assert ap.profiles['sit down'] == ProxemicProfile(**sit)
    assert set(ap.profiles) == {'jump', 'sit down'}           # a table replaces the defaults


def test_bad_profiles():
    with pytest.raises(InputError, match='amplitude'):
        ProxemicProfile(253, 0.2, 0.2, 0.2)       # 253+ are nav2's special values
    with pytest.raises(InputError, match='covariances'):
        ProxemicProfile(100, 0.0, 0.2, 0.2)
    with pytest.raises(InputError, match="'jump': expected keys"):
        ActionProfiles({'jump': dict(amplitude=100, width=2)})


def test_shipped_config_is_the_documented_default():
    import os.path as osp

    from mmengine.config import Config

    from lowlight_mm.social.costmap import SocialCostmap
    root = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
    cfg = Config.fromfile(osp.join(root, 'configs', 'social', 'proxemic_arid5.py'))
    layer = SocialCostmap.from_config(cfg.social_costmap)
    assert layer.profiles.profiles == ActionProfiles().profiles
    assert (layer.cutoff, layer.speed_threshold, layer.profiles.confidence) == (10, 0.1, 0.6)
    with pytest.raises(InputError, match="unknown keys \\['amplitude'\\]"):
        SocialCostmap.from_config({'amplitude': 77})
