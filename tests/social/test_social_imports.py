"""lowlight_mm.social imports neither torch nor any mm* package (nor cv2/yaml until used)."""
import os.path as osp
import subprocess
import sys

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))

# The package's own __init__ registers into mm* registries; load social with a bare
# parent package so the test sees only what social itself pulls in.
CODE = f'''
import sys, types
pkg = types.ModuleType('lowlight_mm'); pkg.__path__ = [{osp.join(ROOT, 'lowlight_mm')!r}]
sys.modules['lowlight_mm'] = pkg
import lowlight_mm.social
heavy = sorted(m for m in sys.modules
               if m.split('.')[0] in ('torch', 'cv2', 'yaml', 'mmengine', 'mmcv', 'mmpose',
                                      'mmaction', 'mmdet'))
print(','.join(heavy))
'''


def test_social_is_light():
    out = subprocess.run([sys.executable, '-c', CODE], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == ''
