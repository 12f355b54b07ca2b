"""
Scenario files: shipped names (``config/scenarios/*.yaml``) or paths, read and validated.

The YAML is parsed here; :func:`ripf_nav.core.simulation.scenarios.parse_scenario` validates the
data.
"""

from __future__ import annotations

from pathlib import Path
from typing import Tuple

from ripf_nav.core.simulation.scenarios import parse_scenario, Scenario, ScenarioError
from ripf_nav.io.resources import config_path
import yaml


def shipped_scenarios() -> Tuple[str, ...]:
    """Return the names of the scenarios shipped in ``config/scenarios``."""
    return tuple(sorted(p.stem for p in config_path('scenarios').glob('*.yaml')))


def scenario_path(name_or_path: str) -> Path:
    """Resolve a shipped scenario name or a path to a YAML file."""
    candidate = Path(name_or_path).expanduser()
    if candidate.suffix in ('.yaml', '.yml') or candidate.parent != Path('.'):
        if not candidate.is_file():
            raise ScenarioError(f'scenario {name_or_path!r}: no such file')
        return candidate
    shipped = config_path('scenarios', f'{name_or_path}.yaml')
    if shipped.is_file():
        return shipped
    if candidate.is_file():
        return candidate
    raise ScenarioError(f'scenario {name_or_path!r}: not a shipped scenario '
                        f'({", ".join(shipped_scenarios())}) nor a file')


def load_scenario(name_or_path: str) -> Scenario:
    """Load and validate a scenario by shipped name or path."""
    path = scenario_path(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ScenarioError(f'{path}: not valid YAML: {str(error).splitlines()[0]}') from None
    except OSError as error:
        raise ScenarioError(f'{path}: cannot read: {error.strerror}') from None
    return parse_scenario(data, str(path))
