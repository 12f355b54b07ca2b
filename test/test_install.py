"""
Install layouts: a colcon workspace, ``pip install .`` and the editable install.

The colcon workspace is what ``ros2 run`` needs; ``--scenario NAME`` resolves to the shipped
file in each layout.
"""

import configparser
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

from helpers import BIN, REPO, run_cli
import pytest

SOURCES = ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'ripf_nav', 'config', 'bags',
           'launch', 'README.md', 'LICENSE')
PY_DIR = f'python{sys.version_info.major}.{sys.version_info.minor}'


def console_scripts():
    """Names of the console scripts that setup.py declares (read from the egg-info or source)."""
    text = (REPO / 'setup.py').read_text()
    start = text.index("'console_scripts': [")
    block = text[start:text.index(']', start)]
    return sorted(line.split('=')[0].strip().strip("'") for line in block.splitlines()[1:]
                  if '=' in line)


def copy_sources(destination: Path) -> Path:
    destination.mkdir(parents=True)
    for name in SOURCES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, destination / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.egg-info'))
        else:
            shutil.copy2(source, destination / name)
    return destination


def resolves_shipped_scenario(executable, env, cwd):
    result = run_cli('plan', '--scenario', 'fixed_local_minima', '--json', env=env, cwd=cwd,
                     executable=executable)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)[0]['outcome'] == 'success'
    code = 'import ripf_nav.io.resources as r; print(r.config_path("scenarios"))'
    where = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                           env=dict(os.environ, **env), cwd=cwd, check=True).stdout.strip()
    return Path(where)


@pytest.mark.slow
def test_colcon_build_gives_the_ros_layout(tmp_path):
    workspace = tmp_path / 'ws'
    copy_sources(workspace / 'src' / 'ripf_nav')
    build = subprocess.run([str(BIN / 'colcon'), 'build', '--base-paths', 'src'],
                           cwd=workspace, capture_output=True, text=True, timeout=600,
                           env=dict(os.environ))
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = workspace / 'install' / 'ripf_nav'
    executables = console_scripts()
    assert 'ripf-nav' in executables
    for name in executables:
        path = prefix / 'lib' / 'ripf_nav' / name
        assert path.is_file() and os.access(path, os.X_OK), name
    share = prefix / 'share' / 'ripf_nav'
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'ripf_nav').is_file()
    assert (share / 'package.xml').read_text() == (REPO / 'package.xml').read_text()
    for config in (REPO / 'config').rglob('*.yaml'):
        assert (share / config.relative_to(REPO)).is_file(), config
    launch_files = sorted(p.name for p in (share / 'launch').glob('*.launch.py'))
    assert launch_files == ['planner.launch.py', 'sim_demo.launch.py'], launch_files

    site = prefix / 'lib' / PY_DIR / 'site-packages'
    env = {'AMENT_PREFIX_PATH': str(prefix), 'PYTHONPATH': str(site)}
    code = ('from ament_index_python.packages import get_package_share_directory, '
            'get_package_prefix\n'
            'print(get_package_share_directory("ripf_nav")); '
            'print(get_package_prefix("ripf_nav"))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=dict(os.environ, **env), check=True).stdout.split()
    assert Path(out[0]) == share and Path(out[1]) == prefix
    # what `ros2 run ripf_nav ripf-nav` executes, from a directory outside the sources
    where = resolves_shipped_scenario(prefix / 'lib' / 'ripf_nav' / 'ripf-nav', env, tmp_path)
    assert where == share / 'config' / 'scenarios'


@pytest.mark.slow
def test_pip_install_resolves_shipped_data(tmp_path):
    source = copy_sources(tmp_path / 'src')
    prefix = tmp_path / 'prefix'
    install = subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                              '--no-build-isolation', '--ignore-installed',
                              '--prefix', str(prefix), str(source)],
                             capture_output=True, text=True, timeout=600, env=dict(os.environ))
    assert install.returncode == 0, install.stderr
    site = prefix / 'lib' / PY_DIR / 'site-packages'
    assert (prefix / 'bin' / 'ripf-nav').is_file()   # pip puts scripts in bin/, not lib/ripf_nav
    shutil.rmtree(source)                              # nothing may come from the sources
    where = resolves_shipped_scenario(prefix / 'bin' / 'ripf-nav', {'PYTHONPATH': str(site)},
                                      tmp_path)
    assert where == prefix / 'share' / 'ripf_nav' / 'config' / 'scenarios'


def test_editable_install_resolves_the_source_tree(tmp_path):
    import ripf_nav
    if Path(ripf_nav.__file__).resolve().parent != REPO / 'ripf_nav':
        pytest.fail('tests must run against the editable install of this checkout '
                    f'(ripf_nav imported from {ripf_nav.__file__}); run make test')
    where = resolves_shipped_scenario(BIN / 'ripf-nav', {}, tmp_path)
    assert where == REPO / 'config' / 'scenarios'


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    cfg = configparser.ConfigParser()
    cfg.read(REPO / 'setup.cfg')
    assert cfg['develop']['script_dir'] == '$base/lib/ripf_nav'
    assert cfg['install']['install_scripts'] == '$base/lib/ripf_nav'
