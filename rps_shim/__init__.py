"""rps_shim: a faithful, fast local stand-in for the Robotarium simulator ``rps`` 2.1.0.

The mirrored surface (``rps_shim.robotarium``, ``rps_shim.robotarium_abc``,
``rps_shim.utilities.*``) has rps 2.1.0's names, keyword names, defaults, shapes and messages.
Everything defined in this file is shim-only:

* ``seed(n)`` / ``get_rng()``: the one ``np.random.Generator`` all shim randomness comes from.
* ``install_rps_alias()``: ``import rps...`` resolves to ``rps_shim...`` (idempotent).
* ``use_shim_if_rps_missing()``: the same, only when a real ``rps`` is not importable.
* ``set_headless(flag)`` / ``is_headless()`` (or ``RPS_SHIM_HEADLESS=1``): every Robotarium built
  afterwards gets ``show_figure=False`` and ``sim_in_real_time=False``; ``with headless():`` does
  the same for one block only.

Importing this package is cheap (numpy only); matplotlib is imported with ``rps_shim.robotarium``.
"""

from rps_shim._alias import install_rps_alias, uninstall_rps_alias, use_shim_if_rps_missing
from rps_shim._config import headless, is_headless, set_headless
from rps_shim._rng import get_rng, seed

__version__ = "2.1.0"  # the rps version whose API is mirrored

__all__ = [
    "get_rng",
    "headless",
    "install_rps_alias",
    "is_headless",
    "seed",
    "set_headless",
    "uninstall_rps_alias",
    "use_shim_if_rps_missing",
]
