"""Action -> proxemic profile: how much room a person gets, by what they are doing.

A :class:`ProxemicProfile` is the parameter set of one person's cost bump,
the ROS ``social_navigation_layers`` ProxemicLayer generalised the way
robotics-upo's ``nav2_social_costmap_plugin`` does it (separate front, rear
and side covariances):

* ``amplitude`` A: the peak cost (1..252, nav2's graded range);
* ``front``: variance (m^2) along the heading in front of the person,
  stretched by speed to ``front * (1 + |v| * factor)``;
* ``rear``: variance along the heading behind the person;
* ``side``: variance across the heading (both halves);
* ``factor``: the speed stretch (ProxemicLayer's ``factor``, 5);
* ``lethal_radius``: metres; cells this close to the person are 254
  (nav2 LETHAL_OBSTACLE), so no planner cuts through their body. 0: none.

ProxemicLayer with all its defaults (amplitude 77, covariance 0.25, factor
5) is ``ProxemicProfile(77, 0.25, 0.25, 0.25, 5)``: :data:`ROS_PROXEMIC_DEFAULT`.

The action -> profile map is a plain dict of plain dicts
(:data:`DEFAULT_PROFILES`), so an mmengine config can hold it::

    social_profiles = dict(
        profiles={**DEFAULT_PROFILES,
                  'jump': dict(amplitude=240, front=1.2, rear=1.2, side=1.2, factor=5,
                               lethal_radius=0.5)},
        confidence=0.6)
    profiles = ActionProfiles.from_config(social_profiles)

Defaults (ARID-5 classes, then the fallbacks), peak cost / variances m^2
front, rear, side / speed factor / lethal radius m:

=========== ==== ==== ==== ==== ====== ======  ==============================
key          A   front rear side factor lethal  why
=========== ==== ==== ==== ==== ====== ======  ==============================
jump        240  1.00 1.00 1.00   5     0.40   dynamic and wide: limbs, landing
pickup      200  0.50 0.35 0.30   5     0.25   transitional: bends forward
stand up    200  0.45 0.30 0.35   5     0.25   transitional: about to move
drink       180  0.20 0.20 0.20   5     0.00   static and small
sit down    180  0.20 0.20 0.20   5     0.00   static and small
moving      200  0.50 0.30 0.30   5     0.25   any other action, speed >= 0.1
static      180  0.25 0.25 0.25   5     0.00   any other action, speed < 0.1
unknown     220  0.60 0.45 0.45   5     0.30   no or unsure recognition
=========== ==== ==== ==== ==== ====== ======  ==============================

The speed factor stays 5 (ProxemicLayer's) everywhere: a static action that
is in fact moving still gets the stretch of its measured speed.

Resolution (:meth:`ActionProfiles.resolve`):

* ``action is None`` (not recognised yet) -> ``'unknown'``;
* an action in the table -> its profile;
* an action not in the table (an NTU-60 class outside ARID-5) -> ``'moving'``
  or ``'static'`` by the measured speed; if the table lacks that fallback it
  is an :class:`~lowlight_mm.utils.cli.InputError`.

Blend law: a recognised action with probability ``p`` below ``confidence``
``c`` is mixed with the ``'unknown'`` profile, parameter-wise and linear in
``p``: ``w = min(p / c, 1)``, ``param = w * param_action + (1 - w) *
param_unknown``. So ``p = 0`` gives the unknown profile, ``p >= c`` the
action's own, and an unsure "drink" is never shrunk toward the small
profile. ``p = None`` counts as 1 (a label without a probability).

Pure Python.
"""
import dataclasses
import math
from typing import Dict, Mapping, Optional

from ..utils.cli import InputError

__all__ = ['ProxemicProfile', 'ActionProfiles', 'DEFAULT_PROFILES', 'ROS_PROXEMIC_DEFAULT',
           'FALLBACK_KEYS', 'blend_profiles']

FALLBACK_KEYS = ('moving', 'static', 'unknown')
MAX_GRADED_COST = 252  # nav2: 253 inscribed, 254 lethal, 255 no information


@dataclasses.dataclass(frozen=True)
class ProxemicProfile:
    """One person's cost bump (see module doc for the meaning of each field)."""

    amplitude: float
    front: float
    rear: float
    side: float
    factor: float = 5.0
    lethal_radius: float = 0.0

    def __post_init__(self):
        vals = dataclasses.astuple(self)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
            raise InputError(f'profile values must be finite numbers, got {self}')
        if not 0 < self.amplitude <= MAX_GRADED_COST:
            raise InputError(f'profile amplitude must be in (0, {MAX_GRADED_COST}] (nav2 graded '
                             f'costs), got {self.amplitude}')
        if min(self.front, self.rear, self.side) <= 0:
            raise InputError(f'profile covariances must be > 0, got front={self.front}, '
                             f'rear={self.rear}, side={self.side}')
        if self.factor < 0 or self.lethal_radius < 0:
            raise InputError(f'profile factor and lethal_radius must be >= 0, got '
                             f'{self.factor}, {self.lethal_radius}')

    @classmethod
    def from_dict(cls, d, name='profile'):
        if isinstance(d, ProxemicProfile):
            return d
        try:
            return cls(**{k: float(v) for k, v in dict(d).items()})
        except TypeError as e:
            fields = [f.name for f in dataclasses.fields(cls)]
            raise InputError(f'social profile {name!r}: expected keys {fields}, got '
                             f'{sorted(dict(d))} ({e})') from None

    def to_dict(self) -> Dict[str, float]:
        return dataclasses.asdict(self)


ROS_PROXEMIC_DEFAULT = ProxemicProfile(amplitude=77.0, front=0.25, rear=0.25, side=0.25,
                                       factor=5.0)

DEFAULT_PROFILES: Dict[str, Dict[str, float]] = {
    'jump': dict(amplitude=240, front=1.0, rear=1.0, side=1.0, factor=5, lethal_radius=0.4),
    'pickup': dict(amplitude=200, front=0.5, rear=0.35, side=0.3, factor=5, lethal_radius=0.25),
    'stand up': dict(amplitude=200, front=0.45, rear=0.3, side=0.35, factor=5,
                     lethal_radius=0.25),
    'drink': dict(amplitude=180, front=0.2, rear=0.2, side=0.2, factor=5, lethal_radius=0.0),
    'sit down': dict(amplitude=180, front=0.2, rear=0.2, side=0.2, factor=5, lethal_radius=0.0),
    'moving': dict(amplitude=200, front=0.5, rear=0.3, side=0.3, factor=5, lethal_radius=0.25),
    'static': dict(amplitude=180, front=0.25, rear=0.25, side=0.25, factor=5, lethal_radius=0.0),
    'unknown': dict(amplitude=220, front=0.6, rear=0.45, side=0.45, factor=5, lethal_radius=0.3),
}


def blend_profiles(a: ProxemicProfile, b: ProxemicProfile, w: float) -> ProxemicProfile:
    """``w * a + (1 - w) * b``, parameter-wise."""
    w = min(max(float(w), 0.0), 1.0)
    return ProxemicProfile(*(w * x + (1.0 - w) * y
                             for x, y in zip(dataclasses.astuple(a), dataclasses.astuple(b))))


class ActionProfiles:
    """The action -> profile table with its fallbacks and blend law (module doc).

    Args:
        profiles (Mapping[str, dict | ProxemicProfile], optional): the table;
            default :data:`DEFAULT_PROFILES`. It replaces the defaults (merge
            them yourself: ``{**DEFAULT_PROFILES, ...}``), so a table without
            fallbacks is possible, and then an unlisted action is an error.
        confidence (float): below this probability the profile blends toward
            ``'unknown'``.
        moving_speed (float): m/s; an unlisted action at this speed or more
            uses ``'moving'``, below it ``'static'``.
    """

    def __init__(self, profiles: Optional[Mapping] = None, confidence: float = 0.6,
                 moving_speed: float = 0.1):
        table = DEFAULT_PROFILES if profiles is None else profiles
        self.profiles = {str(k): ProxemicProfile.from_dict(v, k) for k, v in table.items()}
        if not 0 < confidence <= 1:
            raise InputError(f'social profiles: confidence must be in (0, 1], got {confidence}')
        self.confidence = float(confidence)
        self.moving_speed = float(moving_speed)

    @classmethod
    def from_config(cls, cfg=None):
        """Build from a plain (or mmengine Config) dict: ``profiles``, ``confidence``,
        ``moving_speed``; or from a bare action -> profile dict."""
        if cfg is None:
            return cls()
        if isinstance(cfg, ActionProfiles):
            return cfg
        cfg = dict(cfg)
        if set(cfg) <= {'profiles', 'confidence', 'moving_speed'}:
            return cls(**cfg)
        return cls(profiles=cfg)

    def _get(self, key, action):
        if key not in self.profiles:
            raise InputError(f'social profiles: action {action!r} has no profile and the '
                             f'table has no {key!r} fallback (keys: {sorted(self.profiles)})')
        return self.profiles[key]

    def resolve(self, action: Optional[str], prob: Optional[float] = None,
                speed: float = 0.0) -> ProxemicProfile:
        """The profile of one person.

        Args:
            action (str, optional): the recognised action, None if none yet.
            prob (float, optional): its probability in [0, 1]; None counts as 1.
            speed (float): the person's measured speed in m/s.

        Returns:
            ProxemicProfile: blended per the module doc's law.

        Raises:
            InputError: an action outside the table whose fallback (or
                ``'unknown'``) is missing, or a probability outside [0, 1].
        """
        if action is None:
            return self._get('unknown', action)
        if action in self.profiles:
            base = self.profiles[action]
        else:
            base = self._get('moving' if speed >= self.moving_speed else 'static', action)
        p = 1.0 if prob is None else float(prob)
        if not 0.0 <= p <= 1.0:  # also rejects NaN
            raise InputError(f'social profiles: action {action!r} has probability {prob}, '
                             f'expected a number in [0, 1]')
        w = min(p / self.confidence, 1.0)
        if w >= 1.0:
            return base
        return blend_profiles(base, self._get('unknown', action), w)
