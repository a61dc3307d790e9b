"""nav2 export read back by map_server's documented rules, in every mode, with negate."""
import numpy as np
import pytest

from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap
from lowlight_mm.social.nav2 import (cost_to_occupancy, load_map, occupancy_to_cost, read_pgm,
                                     render_costmap, save_costmap_png, save_map,
                                     save_occupancy_map, write_pgm)
from lowlight_mm.utils.cli import InputError

GRID = GridSpec(0.05, -1.25, 2.5, 37, 23)     # not square: catches transposes


def _all_occupancies(grid):
    """Every occupancy -1..100, laid out over the grid, plus an asymmetric marker."""
    vals = np.resize(np.arange(-1, 101), grid.width * grid.height).reshape(grid.shape)
    return vals.astype(np.int8)


def test_cost_to_occupancy_is_nav2_translation_table():
    c = np.array([0, 1, 2, 100, 127, 251, 252, 253, 254, 255], np.uint8)
    # 1 + 97 (c - 1) // 251, by hand: c=100 -> 1 + 9603 // 251 = 1 + 38 = 39; c=127 -> 1 + 48
    np.testing.assert_array_equal(cost_to_occupancy(c), [0, 1, 1, 39, 49, 97, 98, 99, 100, -1])


def test_occupancy_to_cost_is_static_layer_interpret_value():
    occ = np.array([-1, 0, 50, 99, 100], np.int8)
    np.testing.assert_array_equal(occupancy_to_cost(occ), [255, 0, 0, 0, 254])
    # scale: 50 / 100 * 254 = 127, 99 -> 251.46 -> 251 (truncation)
    np.testing.assert_array_equal(occupancy_to_cost(occ, trinary_costmap=False),
                                  [255, 0, 127, 251, 254])
    np.testing.assert_array_equal(occupancy_to_cost(occ, track_unknown_space=False)[0], 0)


@pytest.mark.parametrize('negate', [False, True])
@pytest.mark.parametrize('mode', ['raw', 'scale', 'trinary'])
def test_round_trip_every_mode(tmp_path, mode, negate):
    occ = _all_occupancies(GRID)
    yml, img = save_occupancy_map(str(tmp_path / 'm.yaml'), occ, GRID, mode=mode,
                                  negate=negate)
    m = load_map(yml)
    assert m.grid == GRID and m.mode == mode and m.negate == negate and m.yaw == 0.0
    if mode == 'trinary':
        # map_saver's classes: <= 25 free, >= 65 occupied, else (and -1) unknown
        o = occ.astype(int)
        expect = np.where(o < 0, -1, np.where(o <= 25, 0, np.where(o >= 65, 100, -1)))
    else:
        expect = occ
    np.testing.assert_array_equal(m.occupancy, expect)
    assert img.endswith('.png' if mode == 'scale' else '.pgm')   # scale + unknown: alpha


def test_costmap_round_trip_raw(tmp_path):
    layer = SocialCostmap()
    static = np.zeros(GRID.shape, np.uint8)
    static[0, :] = 254
    static[:, -1] = 255
    cost = layer([Person(-0.3, 3.0, velocity=(0.5, 0.0), action='jump', prob=0.9)], GRID,
                 static)
    yml, _ = save_map(str(tmp_path / 'c.yaml'), cost, GRID, mode='raw')
    m = load_map(yml)
    np.testing.assert_array_equal(m.occupancy, cost_to_occupancy(cost))
    assert (m.costs()[0, :-1] == 254).all() and (m.costs()[:, -1] == 255).all()


def test_hand_made_images_decode_by_map_io_rules(tmp_path):
    # 2 x 3 image; image row 0 is the top of the map (highest y)
    img = np.array([[0, 254, 191], [127, 42, 200]], np.uint8)
    write_pgm(str(tmp_path / 'h.pgm'), img)
    cases = {
        # occ = 1 - p / 255 -> 0: 1.0, 254: .0039, 191: .2510, 127: .5020, 42: .8353, 200: .2157
        ('trinary', 0): [[100, 0, -1], [-1, 100, 0]],
        # negate: occ = p / 255 -> 0: 0, 254: .996, 191: .749, 127: .498, 42: .165, 200: .784
        ('trinary', 1): [[0, 100, 100], [-1, 0, 100]],
        # scale: rint((occ - .25) / .4 * 100): 191 -> rint(0.245) = 0, 127 -> rint(63.0) = 63
        ('scale', 0): [[100, 0, 0], [63, 100, 0]],
        # raw: the grey itself when <= 100, else -1; negate ignored
        ('raw', 0): [[0, -1, -1], [-1, 42, -1]],
        ('raw', 1): [[0, -1, -1], [-1, 42, -1]],
    }
    for (mode, negate), expect in cases.items():
        (tmp_path / 'h.yaml').write_text(
            f'image: h.pgm\nmode: {mode}\nresolution: 0.1\norigin: [1.0, 2.0, 0.5]\n'
            f'negate: {negate}\noccupied_thresh: 0.65\nfree_thresh: 0.25\n')
        m = load_map(str(tmp_path / 'h.yaml'))
        # map row 0 (lowest y) is the image's bottom row
        np.testing.assert_array_equal(m.occupancy, np.flipud(np.array(expect)),
                                      err_msg=f'{mode} negate={negate}')
        assert m.yaw == 0.5 and m.grid.origin_x == 1.0 and m.grid.resolution == 0.1


def test_png_alpha_rules(tmp_path):
    import cv2
    grey = np.array([[0, 127, 254]], np.uint8)
    alpha = np.array([[255, 255, 0]], np.uint8)
    cv2.imwrite(str(tmp_path / 'a.png'), np.dstack([grey, grey, grey, alpha]))
    for mode, expect in (('scale', [100, 63, -1]),
                         # trinary averages alpha in: (254 * 3 + 0) / 4 = 190.5 -> occ .2529
                         ('trinary', [100, -1, -1])):
        (tmp_path / 'a.yaml').write_text(
            f'image: a.png\nmode: {mode}\nresolution: 0.1\norigin: [0, 0, 0]\n'
            'negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n')
        np.testing.assert_array_equal(load_map(str(tmp_path / 'a.yaml')).occupancy[0], expect)


def test_export_errors(tmp_path):
    occ = _all_occupancies(GRID)
    with pytest.raises(InputError, match='transparency'):
        save_occupancy_map(str(tmp_path / 's.yaml'), occ, GRID, mode='scale', image_format='pgm')
    with pytest.raises(InputError, match='mode'):
        save_occupancy_map(str(tmp_path / 's.yaml'), occ, GRID, mode='rgb')
    with pytest.raises(InputError, match="missing key 'resolution'"):
        (tmp_path / 'bad.yaml').write_text('image: x.pgm\n')
        load_map(str(tmp_path / 'bad.yaml'))
    assert not (tmp_path / 's.yaml').exists()


def test_pgm_reader_header_comments_and_ascii(tmp_path):
    (tmp_path / 'a.pgm').write_bytes(b'P2\n# made by hand\n3 2\n255\n0 1 2\n3 4 255\n')
    np.testing.assert_array_equal(read_pgm(str(tmp_path / 'a.pgm')), [[0, 1, 2], [3, 4, 255]])
    img = np.arange(12, dtype=np.uint8).reshape(3, 4)
    write_pgm(str(tmp_path / 'b.pgm'), img)
    assert (tmp_path / 'b.pgm').read_bytes()[:11] == b'P5\n4 3\n255\n'
    np.testing.assert_array_equal(read_pgm(str(tmp_path / 'b.pgm')), img)


def test_picture(tmp_path):
    grid = GridSpec(0.05, 0.0, 0.0, 120, 80)
    people = [Person(1.5, 2.0, action='jump', prob=0.9)]       # still: 2.5 m cutoff radius
    cost = SocialCostmap()(people, grid)
    img = save_costmap_png(str(tmp_path / 'p.png'), cost, grid, people, cell_px=4)
    import cv2
    back = cv2.imread(str(tmp_path / 'p.png'))
    np.testing.assert_array_equal(back, img)
    assert img.shape == (80 * 4, 120 * 4, 3)
    # far corner is free (white); the lethal core is dark red; +y up (row flip)
    assert tuple(img[2, -3]) == (255, 255, 255)                # (6, 4) m: 4.9 m away
    row = 80 * 4 - int(2.0 / 0.05 * 4) - 12                  # just above the person
    assert tuple(img[row + 24, int(1.5 / 0.05 * 4) - 12]) == (0, 0, 140)
    assert render_costmap(cost, grid).shape[:2] == (80 * 6, 120 * 6)   # 800 // 120 px a cell
