"""``import rps...`` → ``rps_shim...``: a meta-path finder (shim-only).

After ``install_rps_alias()``, importing ``rps`` or any ``rps.<sub>`` returns the very module object
``rps_shim.<sub>`` (so ``rps.robotarium.Robotarium is rps_shim.robotarium.Robotarium``), and
``from rps.utilities.misc import *`` gives the shim's names.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType

ALIAS = "rps"
TARGET = "rps_shim"


class _AliasLoader(importlib.abc.Loader):
    """Loads ``rps.x`` by importing ``rps_shim.x`` and handing back that module object."""

    def __init__(self, target_name: str) -> None:
        self._target_name = target_name
        self._target_spec = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        module = importlib.import_module(self._target_name)
        self._target_spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        # The import system has just set module.__spec__ to the alias spec; give the shim module
        # its own spec back so reload()/pickling/inspect keep working on it.
        if self._target_spec is not None:
            module.__spec__ = self._target_spec


class RpsAliasFinder(importlib.abc.MetaPathFinder):
    """Resolves ``rps`` and ``rps.*`` to ``rps_shim`` and ``rps_shim.*``."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != ALIAS and not fullname.startswith(ALIAS + "."):
            return None
        target_name = TARGET + fullname[len(ALIAS) :]
        try:
            target_spec = importlib.util.find_spec(target_name)
        except ModuleNotFoundError:
            return None
        if target_spec is None:
            return None
        return importlib.machinery.ModuleSpec(
            fullname,
            _AliasLoader(target_name),
            is_package=target_spec.submodule_search_locations is not None,
        )


def _installed() -> RpsAliasFinder | None:
    for finder in sys.meta_path:
        if isinstance(finder, RpsAliasFinder):
            return finder
    return None


def install_rps_alias() -> None:
    """Make ``import rps...`` resolve to the shim, for this process (idempotent).

    A real ``rps`` already imported is left in ``sys.modules`` untouched; a real ``rps`` that is
    installed but not yet imported is shadowed (the finder goes first on ``sys.meta_path``).
    """
    if _installed() is None:
        sys.meta_path.insert(0, RpsAliasFinder())


def uninstall_rps_alias() -> None:
    """Remove the finder and every ``rps``/``rps.*`` entry it put into ``sys.modules``."""
    finder = _installed()
    if finder is not None:
        sys.meta_path.remove(finder)
    for name in list(sys.modules):
        aliased = name == ALIAS or name.startswith(ALIAS + ".")
        if aliased and getattr(sys.modules[name], "__name__", "").startswith(TARGET):
            del sys.modules[name]


def use_shim_if_rps_missing() -> bool:
    """Install the alias only when a real ``rps`` is not importable.

    Returns:
        True if the shim now serves ``import rps`` (installed now or before), False if the real
        ``rps`` will be used (nothing was changed).
    """
    if _installed() is not None:
        return True
    if ALIAS in sys.modules or importlib.util.find_spec(ALIAS) is not None:
        return False
    install_rps_alias()
    return True
