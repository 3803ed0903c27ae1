"""The patrol package's docs name things that exist: every ``module.name`` reference resolves."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import stl_cbf.patrol

ROOT = Path(__file__).resolve().parents[3]
MODULES = sorted(m.name for m in pkgutil.iter_modules(stl_cbf.patrol.__path__))
# ``planner.plan_all``, ``gridtime.GridReplanner.replan``: a patrol module, then attributes
REFERENCE = re.compile(r"``(" + "|".join(MODULES) + r")((?:\.[A-Za-z_]\w*)+)``")


def references() -> list[tuple[str, str, str]]:
    files = [*sorted((ROOT / "stl_cbf" / "patrol").glob("*.py")), ROOT / "patrol.py"]
    out = []
    for path in files:
        for match in REFERENCE.finditer(path.read_text("utf-8")):
            out.append((path.name, match.group(1), match.group(2)))
    return out


def test_every_module_reference_in_the_patrol_sources_resolves():
    refs = references()
    missing = []
    for where, module, attrs in refs:
        obj = importlib.import_module(f"stl_cbf.patrol.{module}")
        for name in attrs.lstrip(".").split("."):
            if not hasattr(obj, name):
                missing.append(f"{where}: ``{module}{attrs}``")
                break
            obj = getattr(obj, name)
    assert missing == []
    assert ("parameters.py", "gridtime", ".GridReplanner.replan") in refs  # (the test sees it)
