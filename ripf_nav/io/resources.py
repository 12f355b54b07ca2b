"""
Find the package's shipped data (``config/``) the same way under every install.

Search order:

1. the installed data next to this module: an ancestor directory holding
   ``share/ripf_nav/config`` (``pip install .`` into a venv or prefix, and colcon's
   ``install/ripf_nav`` prefix);
2. the source tree this module lives in (``pip install -e .`` or a checkout on ``PYTHONPATH``):
   an ancestor holding ``package.xml`` and ``config/``;
3. the ament index of a sourced ROS workspace (``AMENT_PREFIX_PATH``), read with the standard
   library (``share/ament_index/resource_index/packages/ripf_nav``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator, Optional

PACKAGE_NAME = 'ripf_nav'


def _candidates(module_file: Path, environ: dict) -> Iterator[Path]:
    ancestors = list(module_file.resolve().parents)
    for ancestor in ancestors:
        yield ancestor / 'share' / PACKAGE_NAME
    for ancestor in ancestors:
        if (ancestor / 'package.xml').is_file():
            yield ancestor
    for prefix in environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and (Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
                       / PACKAGE_NAME).is_file():
            yield Path(prefix) / 'share' / PACKAGE_NAME


def share_directory(environ: Optional[dict] = None) -> Path:
    """
    Return the directory holding ``package.xml`` and ``config/`` for the running code.

    Raises
    ------
    FileNotFoundError
        When no install layout or source tree provides ``config/``.

    """
    env = dict(os.environ) if environ is None else environ
    for candidate in _candidates(Path(__file__), env):
        if (candidate / 'config' / 'scenarios').is_dir():
            return candidate
    raise FileNotFoundError(f'cannot find the {PACKAGE_NAME} config directory: reinstall the '
                            'package (pip install . or colcon build)')


def config_path(*parts: str) -> Path:
    """Return a path under the shipped ``config/`` directory."""
    return share_directory() / 'config' / Path(*parts)
