"""lowlight-mm: robust skeleton-based action recognition in the dark, as an OpenMMLab plugin."""
import os
import os.path as osp
import shutil
import sys

from setuptools import find_packages, setup

HERE = osp.dirname(osp.abspath(__file__))


def read_version():
    ns = {}
    with open(osp.join(HERE, 'lowlight_mm', 'version.py')) as f:
        exec(f.read(), ns)
    return ns['__version__']


def read_requirements(name):
    with open(osp.join(HERE, 'requirements', name)) as f:
        return [ln.split('#')[0].strip() for ln in f if ln.split('#')[0].strip()]


def add_mim_extension():
    """Ship configs/ as lowlight_mm/.mim/configs, as OpenMMLab packages do.

    Editable installs get a symlink so edits show up at once; wheels and sdists
    get a copy. mmengine's ``Config.fromfile('lowlight_mm::pose/x.py')`` and
    :func:`lowlight_mm.utils.get_config_path` find the configs there.
    """
    editable = any(cmd in sys.argv for cmd in ('develop', 'editable_wheel'))
    src = osp.join(HERE, 'configs')
    dst_dir = osp.join(HERE, 'lowlight_mm', '.mim')
    dst = osp.join(dst_dir, 'configs')
    os.makedirs(dst_dir, exist_ok=True)
    if osp.islink(dst) or osp.isfile(dst):
        os.remove(dst)
    elif osp.isdir(dst):
        shutil.rmtree(dst)
    if editable:
        os.symlink(osp.relpath(src, dst_dir), dst)
    else:
        shutil.copytree(src, dst)


if __name__ == '__main__':
    add_mim_extension()
    setup(
        name='lowlight-mm',
        version=read_version(),
        description=__doc__,
        long_description=open(osp.join(HERE, 'README.md')).read(),
        long_description_content_type='text/markdown',
        license='Apache-2.0',
        python_requires='>=3.9',
        packages=find_packages(exclude=('tests', 'tests.*', 'configs', 'tools', 'benchmarks')),
        include_package_data=True,
        package_data={'lowlight_mm': ['.mim/configs/**/*.py']},
        install_requires=read_requirements('runtime.txt'),
        extras_require={
            'tests': read_requirements('tests.txt'),
            'bench': read_requirements('bench.txt'),
            # The pinned stack; tools/setup_env.sh installs it in the right order.
            'mim': read_requirements('mminstall.txt'),
        },
        zip_safe=False,
    )
