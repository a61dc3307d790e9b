"""The social cost layer against independent evaluations of its formula."""
import math

import numpy as np
import pytest

from lowlight_mm.social import costmap as cm
from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap, proxemic_costmap
from lowlight_mm.social.profiles import ROS_PROXEMIC_DEFAULT, ProxemicProfile
from lowlight_mm.utils.cli import InputError


# ---------------------------------------------------------------------------
# Independent transcription of ProxemicLayer::updateCosts (wg-perception/people,
# social_navigation_layers/src/proxemic_layer.cpp), one cell at a time, with
# its own gaussian() (h, atan2, cos(angle - skew)) and shortest_angular_distance.
# ---------------------------------------------------------------------------
def _ros_gaussian(x, y, x0, y0, amp, varx, vary, skew):
    dx, dy = x - x0, y - y0
    h = math.sqrt(dx * dx + dy * dy)
    angle = math.atan2(dy, dx)
    mx = math.cos(angle - skew) * h
    my = math.sin(angle - skew) * h
    return amp * math.exp(-(mx ** 2 / (2.0 * varx) + my ** 2 / (2.0 * vary)))


def _ros_radius(cutoff, amp, var):
    return math.sqrt(-2 * var * math.log(cutoff / amp))


def _shortest_angular_distance(a, b):
    d = math.fmod(b - a, 2 * math.pi)
    if d > math.pi:
        d -= 2 * math.pi
    elif d < -math.pi:
        d += 2 * math.pi
    return d


def ros_proxemic_reference(people, res, origin_x, origin_y, width, height, master=None,
                           amp=77.0, covar=0.25, fac=5.0, cutoff=10.0):
    grid = np.zeros((height, width), np.uint8) if master is None else master.copy()
    for px, py, vx, vy in people:
        angle = math.atan2(vy, vx)
        mag = math.sqrt(vx ** 2 + vy ** 2)
        factor = 1.0 + mag * fac
        base = _ros_radius(cutoff, amp, covar)
        point = _ros_radius(cutoff, amp, covar * factor)
        w = h = max(1, int((base + point) / res))
        oy = py - base if math.sin(angle) > 0 else py + (point - base) * math.sin(angle) - base
        ox = px - base if math.cos(angle) >= 0 else px + (point - base) * math.cos(angle) - base
        dx, dy = int((ox - origin_x) / res), int((oy - origin_y) / res)
        start_x, start_y, end_x, end_y = 0, 0, w, h
        if dx < 0:
            start_x = -dx
        elif dx + w > width:
            end_x = max(0, width - dx)
        if start_x + dx < 0:
            start_x = -dx
        if end_x + dx > width:
            end_x = width - dx
        if dy < 0:
            start_y = -dy
        elif dy + h > height:
            end_y = max(0, height - dy)
        if start_y + dy < 0:
            start_y = -dy
        if end_y + dy > height:
            end_y = height - dy
        bx, by = ox + res / 2, oy + res / 2
        for i in range(start_x, end_x):
            for j in range(start_y, end_y):
                old = int(grid[j + dy, i + dx])
                if old == 255:
                    continue
                x, y = bx + i * res, by + j * res
                diff = _shortest_angular_distance(angle, math.atan2(y - py, x - px))
                if abs(diff) < math.pi / 2:
                    a = _ros_gaussian(x, y, px, py, amp, covar * factor, covar, angle)
                else:
                    a = _ros_gaussian(x, y, px, py, amp, covar, covar, 0)
                if a < cutoff:
                    continue
                grid[j + dy, i + dx] = max(int(a), old)
    return grid


def _random_people(rng, n, lo, hi, moving=True):
    out = []
    for _ in range(n):
        v = rng.uniform(-2, 2, 2) if moving else np.zeros(2)
        out.append((float(rng.uniform(lo, hi)), float(rng.uniform(lo, hi)), float(v[0]),
                    float(v[1])))
    return out


@pytest.mark.parametrize('seed', range(6))
def test_ros_defaults_reproduced_exactly(seed):
    rng = np.random.default_rng(seed)
    res = (0.05, 0.1, 0.07)[seed % 3]
    # negative origin and people near/over the borders exercise the truncation toward zero
    grid = GridSpec(res, -0.83 + 0.11 * seed, 0.29 - 0.2 * seed, 70 + seed, 64)
    people = _random_people(rng, 4, -1.0, 5.0, moving=seed % 3 != 0)
    ref = ros_proxemic_reference(people, res, grid.origin_x, grid.origin_y, grid.width,
                                 grid.height)
    ours = proxemic_costmap([Person(x, y, velocity=(vx, vy)) for x, y, vx, vy in people], grid)
    assert ours.dtype == np.uint8
    assert 60 <= ref.max() <= 77
    assert (ref > 0).sum() > 100
    np.testing.assert_array_equal(ours, ref)
    # the generic layer with ProxemicLayer's profile is the same layer
    layer = SocialCostmap(ROS_PROXEMIC_DEFAULT)
    np.testing.assert_array_equal(layer([(x, y, None, (vx, vy)) for x, y, vx, vy in people],
                                        grid), ref)


def test_ros_every_heading_exactly():
    grid = GridSpec(0.05, 0.0, 0.0, 200, 200)
    for k, th in enumerate(np.linspace(-math.pi, math.pi, 25)):
        for speed in (0.0, 0.4, 1.3):
            p = (5.0 + 0.013 * k, 4.987, speed * math.cos(th), speed * math.sin(th))
            ref = ros_proxemic_reference([p], 0.05, 0.0, 0.0, 200, 200)
            ours = proxemic_costmap([Person(p[0], p[1], velocity=p[2:])], grid)
            np.testing.assert_array_equal(ours, ref, err_msg=f'heading {th}, speed {speed}')


def test_ros_unknown_cells_of_master_untouched_and_merge_by_max():
    rng = np.random.default_rng(7)
    grid = GridSpec(0.05, 0.0, 0.0, 90, 80)
    master = rng.choice(np.array([0, 30, 60, 254, 255], np.uint8), size=grid.shape,
                        p=[0.6, 0.1, 0.1, 0.1, 0.1])
    people = _random_people(rng, 3, 1.0, 3.5)
    ref = ros_proxemic_reference(people, 0.05, 0.0, 0.0, 90, 80, master=master)
    ours = proxemic_costmap([Person(x, y, velocity=(vx, vy)) for x, y, vx, vy in people], grid,
                            static_map=master)
    np.testing.assert_array_equal(ours, ref)
    assert (ours[master == 255] == 255).all()


def test_hand_worked_values_at_cell_centres():
    # person on a cell centre, heading +x at 1 m/s: front variance 0.25 * (1 + 5) = 1.5
    grid = GridSpec(0.5, -5.0, -5.0, 20, 20)   # centres at -4.75, -4.25, ..., person at 0.25
    layer = SocialCostmap(ROS_PROXEMIC_DEFAULT, convention='exact')
    c = layer([Person(0.25, 0.25, velocity=(1.0, 0.0))], grid)
    i = j = 10                                  # the person's cell
    assert c[j, i] == 77
    assert c[j, i + 1] == int(77 * math.exp(-0.25 / 3.0)) == 70     # 0.5 m ahead
    assert c[j, i - 1] == int(77 * math.exp(-0.25 / 0.5)) == 46     # 0.5 m behind
    assert c[j + 1, i] == 46                                       # 0.5 m to the left
    assert c[j, i + 4] == int(77 * math.exp(-4.0 / 3.0)) == 20     # 2 m ahead
    assert c[j, i - 3] == 0   # 1.5 m behind: 77 exp(-4.5) = 0.86 < cutoff 10
    # radius of the cutoff behind: sqrt(-2 * 0.25 * ln(10 / 77)) = 1.0103 m: 1.0 m is in
    assert c[j, i - 2] == int(77 * math.exp(-2.0)) == 10


def _exact_reference(people_kin, profile, grid, cutoff=10.0):
    """Every cell centre of the grid, no window: the generalised formula."""
    out = np.zeros(grid.shape, np.uint8)
    xs, ys = grid.cell_centres()
    for x0, y0, th, speed in people_kin:
        var_f = profile.front * (1 + speed * profile.factor)
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                dx, dy = x - x0, y - y0
                along = dx * math.cos(th) + dy * math.sin(th)
                across = -dx * math.sin(th) + dy * math.cos(th)
                varx = var_f if along > 0 else profile.rear
                a = profile.amplitude * math.exp(-(along ** 2 / (2 * varx)
                                                   + across ** 2 / (2 * profile.side)))
                v = int(a) if a >= cutoff else 0
                if profile.lethal_radius and math.hypot(dx, dy) <= profile.lethal_radius:
                    v = 254
                out[j, i] = max(out[j, i], v)
    return out


def test_exact_convention_matches_full_grid_evaluation_for_asymmetric_profile():
    prof = ProxemicProfile(amplitude=200, front=0.5, rear=0.2, side=0.35, factor=3,
                           lethal_radius=0.3)
    grid = GridSpec(0.1, -3.0, -2.0, 60, 50)
    kin = [(0.3, 0.4, 0.7, 1.2), (-1.5, 1.1, -2.5, 0.0), (2.6, -1.8, 3.0, 0.5),
           (-3.2, 2.9, 0.3, 0.8), (50.0, 50.0, 0.0, 0.0)]   # over the corner; far off
    people = [Person(x, y, heading=th, velocity=s) for x, y, th, s in kin]
    ours = SocialCostmap(prof, convention='exact')(people, grid)
    ref = _exact_reference(kin, prof, grid)
    assert (ref == 254).any() and ((ref > 0) & (ref < 254)).sum() > 300
    np.testing.assert_array_equal(ours, ref)


def test_people_merge_by_max():
    grid = GridSpec(0.05, 0.0, 0.0, 120, 100)
    layer = SocialCostmap()
    a = Person(2.0, 2.5, velocity=(1.0, 0.0), action='pickup', prob=0.9)
    b = Person(3.0, 2.4, velocity=(-0.5, 0.2), action='jump', prob=0.95)
    both = layer([a, b], grid)
    np.testing.assert_array_equal(both, np.maximum(layer([a], grid), layer([b], grid)))


def test_static_map_unknown_keep_or_overwrite():
    grid = GridSpec(0.1, 0.0, 0.0, 40, 40)
    static = np.zeros(grid.shape, np.uint8)
    static[:, :20] = 255      # left half unknown
    static[5, 30] = 254
    p = [Person(2.0, 2.0, action='jump', prob=1.0)]
    alone = SocialCostmap()(p, grid)
    keep = SocialCostmap()(p, grid, static)
    over = SocialCostmap(static_unknown='overwrite')(p, grid, static)
    assert (keep[:, :20] == 255).all()
    np.testing.assert_array_equal(keep[:, 20:], np.maximum(alone[:, 20:], static[:, 20:]))
    left = alone[:, :20]
    np.testing.assert_array_equal(over[:, :20], np.where(left > 0, left, 255))
    assert over[5, 30] == 254


def test_nan_position_is_one_line_error():
    grid = GridSpec(0.05, 0.0, 0.0, 10, 10)
    with pytest.raises(InputError, match=r'person 1: position') as e:
        SocialCostmap()([Person(1.0, 1.0), Person(float('nan'), 0.2)], grid)
    assert '\n' not in str(e.value)
    with pytest.raises(InputError, match='velocity'):
        SocialCostmap()([Person(1.0, 1.0, velocity=(np.nan, 0.0))], grid)


def test_too_big_grid_is_one_line_error_not_memory_error(monkeypatch):
    with pytest.raises(InputError, match='over the cap') as e:
        GridSpec.from_extent(0, 0, 1000.0, 1000.0, 0.001)   # 10^12 cells
    assert '\n' not in str(e.value)
    with pytest.raises(InputError, match='over the cap'):
        GridSpec(0.05, 0, 0, 1 << 15, 1 << 14)
    # under the cap but over what the machine has free: refused when the layers are made
    monkeypatch.setattr(cm, '_available_bytes', lambda: 10 * 2**20)
    big = GridSpec(0.05, 0, 0, 4000, 4000)  # 3 layers of 16 M cells: 46 MiB > 10 MiB
    with pytest.raises(InputError, match='MiB available') as e:
        SocialCostmap()([], big)
    assert '\n' not in str(e.value)
    assert SocialCostmap()([], GridSpec(0.05, 0, 0, 400, 400)).shape == (400, 400)


def test_a_valid_map_loads_on_a_busy_machine(tmp_path, monkeypatch):
    # The memory free at the moment says nothing about a map that is already read:
    # a grid is a value, and only allocating layers on it asks for memory.
    from lowlight_mm.social.nav2 import load_map, save_map
    grid = GridSpec(0.1, -1.0, 2.0, 30, 20)
    cost = np.zeros(grid.shape, np.uint8)
    cost[5:8, 10:20] = 254
    save_map(str(tmp_path / 'm.yaml'), cost, grid)
    monkeypatch.setattr(cm, '_available_bytes', lambda: 1)
    m = load_map(str(tmp_path / 'm.yaml'))
    assert m.grid == grid and int((m.occupancy == 100).sum()) == 30
    with pytest.raises(InputError, match='MiB available'):
        SocialCostmap()([], m.grid)


def _area_ge(cost, grid, level=128):
    return float(((cost >= level) & (cost <= 252)).sum() + (cost == 254).sum()) * \
        grid.resolution ** 2


def test_moving_and_jumping_get_at_least_twice_the_area_of_standing_still():
    from lowlight_mm.social.profiles import DEFAULT_PROFILES, ProxemicProfile
    grid = GridSpec(0.02, -5.0, -5.0, 500, 500)
    layer = SocialCostmap(convention='exact')
    still = layer([Person(0.0, 0.0, action='sit down', prob=1.0)], grid)
    unlisted_still = layer([Person(0.0, 0.0, action='wave', prob=1.0)], grid)   # 'static'
    moving = layer([Person(-2.0, 0.0, velocity=(2.0, 0.0), action='walk', prob=1.0)], grid)
    jump = layer([Person(0.0, 0.0, action='jump', prob=1.0)], grid)
    a_still, a_static = _area_ge(still, grid), _area_ge(unlisted_still, grid)
    a_move, a_jump = _area_ge(moving, grid), _area_ge(jump, grid)

    # closed form: cost >= 128 inside the half-ellipses r^2 = 2 var ln(A / 128)
    def half_ellipses(p, speed):
        pr = ProxemicProfile(**p)
        k = 2 * math.log(pr.amplitude / 128)
        rf = math.sqrt(k * pr.front * (1 + speed * pr.factor))
        rr, rs = math.sqrt(k * pr.rear), math.sqrt(k * pr.side)
        return math.pi / 2 * rs * (rf + rr)

    for area, key, speed in ((a_static, 'static', 0.0), (a_move, 'moving', 2.0),
                             (a_jump, 'jump', 0.0)):
        assert area == pytest.approx(half_ellipses(DEFAULT_PROFILES[key], speed), rel=0.03)
    assert a_move >= 2 * max(a_still, a_static)
    assert a_jump >= 2 * max(a_still, a_static)
