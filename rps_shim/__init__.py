"""rps_shim: a faithful, fast local stand-in for the Robotarium simulator ``rps`` 2.1.0.

The mirrored surface (``rps_shim.robotarium``, ``rps_shim.robotarium_abc``,
``rps_shim.utilities.*``) has rps 2.1.0's names, keyword names, defaults, shapes and messages.
Everything defined in this file is shim-only:

* ``seed(n)`` / ``get_rng()``: the process-wide ``np.random.Generator`` shim randomness comes
  from; ``with rng_scope(n):`` a fresh ``np.random.default_rng(n)`` for the current thread only.
  Each Robotarium captures ``get_rng()`` when built and draws only from that generator.
  ``seed_like_rps(n)``: rps's own two streams after ``np.random.seed(n)``/``random.seed(n)``,
  drawn in rps's order (what ``python -m rps_shim run --seed N`` uses).
* ``install_rps_alias()``: ``import rps...`` resolves to ``rps_shim...`` (idempotent).
* ``use_shim_if_rps_missing()``: the same, only when a real ``rps`` is not importable.
* ``set_headless(flag)`` / ``is_headless()`` (or ``RPS_SHIM_HEADLESS=1``): every Robotarium built
  afterwards gets ``show_figure=False`` and ``sim_in_real_time=False``; ``with headless():`` does
  the same for one block only. ``keep_figures=True`` (``RPS_SHIM_HEADLESS=figures``, what
  ``python -m rps_shim run --headless`` uses) keeps the figure objects but never renders them.

Importing this package is cheap (numpy only); matplotlib is imported with ``rps_shim.robotarium``.
"""

from rps_shim import __version__  # noqa: F401  (a module, as in rps; .__version__ = "2.1.0")
from rps_shim._alias import install_rps_alias, uninstall_rps_alias, use_shim_if_rps_missing
from rps_shim._config import headless, is_headless, keeps_figures, set_headless
from rps_shim._rng import get_rng, rng_scope, seed, seed_like_rps

__all__ = [
    "get_rng",
    "headless",
    "install_rps_alias",
    "is_headless",
    "keeps_figures",
    "rng_scope",
    "seed",
    "seed_like_rps",
    "set_headless",
    "uninstall_rps_alias",
    "use_shim_if_rps_missing",
]
