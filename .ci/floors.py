"""Print the declared dependency floors of pyproject.toml as exact pins.

``python .ci/floors.py [EXTRA ...]`` prints one ``name==version`` line for
every ``name>=version`` of ``[project] dependencies`` and of the named
optional extras, for ``pip install -r``. A requirement without a ``>=`` floor
(or with any other operator) is an error: every dependency must declare a
floor that CI installs and runs.
"""

import re
import sys
import tomllib
from pathlib import Path

FLOOR = re.compile(r"^\s*([A-Za-z0-9_.\-]+(?:\[[A-Za-z0-9_,.\-]+\])?)\s*>=\s*([0-9][A-Za-z0-9.]*)\s*$")


def floors(project: dict, extras: list[str]) -> list[str]:
    """Exact pins ``name==version`` for the dependencies and the given extras."""
    requirements = list(project["dependencies"])
    for extra in extras:
        requirements += project["optional-dependencies"][extra]
    pins = []
    for requirement in requirements:
        match = FLOOR.match(requirement)
        if match is None:
            sys.exit(f"floors.py: {requirement!r} is not of the form 'name>=version'")
        pins.append(f"{match[1]}=={match[2]}")
    return pins


if __name__ == "__main__":
    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
    print("\n".join(floors(project, sys.argv[1:])))
