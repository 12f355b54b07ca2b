"""ament_python package ripf_nav; the version lives in package.xml only."""

from pathlib import Path
import re

from setuptools import find_packages, setup

PACKAGE = 'ripf_nav'
HERE = Path(__file__).resolve().parent
VERSION = re.search(r'<version>([^<]+)</version>', (HERE / 'package.xml').read_text()).group(1)


def tree(folder):
    """data_files entries that install ``folder`` under share/ripf_nav, keeping its layout."""
    entries = {}
    for path in sorted((HERE / folder).rglob('*')):
        if path.is_file() and '__pycache__' not in path.parts:
            rel = path.relative_to(HERE)
            entries.setdefault(str(Path('share') / PACKAGE / rel.parent), []).append(str(rel))
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks', 'benchmarks.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ] + tree('config') + tree('bags') + tree('launch'),
    install_requires=['numpy', 'PyYAML', 'matplotlib', 'mcap>=1.6', 'rosbags'],
    extras_require={'test': ['pytest', 'hypothesis', 'mcap-ros2-support'],
                    'dask': ['dask[distributed]']},
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='ripf_nav maintainers',
    maintainer_email='maintainers@ripf-nav.invalid',
    description='RI-APF planner and adaptive velocity tracking for the Turtlebot3 Burger',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'ripf-nav = ripf_nav.cli.main:console_main',
            'planner_node = ripf_nav.ros.planner_node:main',
            'sim_robot_node = ripf_nav.ros.sim_node:main',
            'recorder_node = ripf_nav.ros.recorder:main',
        ],
    },
)
