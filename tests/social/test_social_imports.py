"""lowlight_mm.social imports neither torch nor any mm* package (nor cv2/yaml until used)."""
import os.path as osp
import subprocess
import sys

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))

CODE = '''
import sys
import lowlight_mm.social
heavy = sorted(m for m in sys.modules
               if m.split('.')[0] in ('torch', 'cv2', 'yaml', 'mmengine', 'mmcv', 'mmpose',
                                      'mmaction', 'mmdet'))
print('heavy', heavy)
'''


def test_social_is_light():
    out = subprocess.run([sys.executable, '-c', CODE], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=120)
    assert out.stdout.strip() == 'heavy []', out.stdout + out.stderr
