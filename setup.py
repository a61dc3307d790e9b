"""lowlight-mm: robust skeleton-based action recognition in the dark, as an OpenMMLab plugin."""
import os
import os.path as osp
import shutil

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

HERE = osp.dirname(osp.abspath(__file__))


def read_version():
    ns = {}
    with open(osp.join(HERE, 'lowlight_mm', 'version.py')) as f:
        exec(f.read(), ns)
    return ns['__version__']


def read_requirements(name):
    with open(osp.join(HERE, 'requirements', name)) as f:
        return [ln.split('#')[0].strip() for ln in f if ln.split('#')[0].strip()]


# What ships under lowlight_mm/.mim/, as mmpose's setup.py ships it: configs
# (with their metafile.yml) and the model-index.yml that `mim search` reads.
MIM_FILES = ('configs', 'model-index.yml')


class BuildPyWithConfigs(build_py):
    """Ship configs/ and model-index.yml under lowlight_mm/.mim/, as OpenMMLab packages do.

    Wheels get a copy inside the build tree (the checkout is not touched);
    editable installs get a symlink in the checkout, so edits show up at
    once. :func:`lowlight_mm.get_config_path` and mim find them there.
    """

    def run(self):
        super().run()
        for name in MIM_FILES:
            src = osp.join(HERE, name)
            if getattr(self, 'editable_mode', False):
                link = osp.join(HERE, 'lowlight_mm', '.mim', name)
                if not osp.lexists(link):
                    os.makedirs(osp.dirname(link), exist_ok=True)
                    os.symlink(osp.relpath(src, osp.dirname(link)), link)
                continue
            dst = osp.join(self.build_lib, 'lowlight_mm', '.mim', name)
            if osp.islink(dst):
                os.remove(dst)
            if osp.isdir(src):
                shutil.copytree(src, dst, dirs_exist_ok=True)
            else:
                os.makedirs(osp.dirname(dst), exist_ok=True)
                shutil.copyfile(src, dst)


if __name__ == '__main__':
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
        cmdclass={'build_py': BuildPyWithConfigs},
        install_requires=read_requirements('runtime.txt'),
        extras_require={
            'tests': read_requirements('tests.txt'),
            'bench': read_requirements('bench.txt'),
            # The pinned stack; tools/setup_env.sh installs it in the right order.
            'mim': read_requirements('mminstall.txt'),
        },
        zip_safe=False,
    )
