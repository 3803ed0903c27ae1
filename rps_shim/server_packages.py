"""What the Robotarium server offers an upload: Python packages, standard library, upload rules.

Facts, kept as data (shim-only; not part of the rps surface):

* ``SERVER_PACKAGES``: distribution name -> version, copied from the simulator repository's
  ``libraries.txt`` ("The current list of libraries supported by the robotarium", 2026-03;
  github.com/robotarium/robotarium_python_simulator). No cvxpy, no clarabel, no osqp, no
  pandas, no jax.
* ``IMPORT_NAMES``: distribution -> the top-level module names it installs (each wheel's
  ``top_level.txt``/RECORD; general knowledge of those packages, not part of ``libraries.txt``).
  A distribution missing here imports under its own name with ``-`` replaced by ``_``.
* ``SERVER_PYTHON``: (3, 10). Not published; inferred from ``libraries.txt``:
  the pins are the last releases that support 3.10, and the list has the ``tomli`` and
  ``exceptiongroup`` backports that only Python < 3.11 pulls in).
* ``stdlib_modules()``: the Python 3.10 standard library's top-level names. Computed from
  ``sys.stdlib_module_names`` of the *running* interpreter (3.10 or newer), corrected by the
  differences measured between CPython 3.10.13, 3.11.7, 3.12.1 and 3.13.0 (``_ADDED_AFTER_3_10``,
  ``_REMOVED_AFTER_3_10``). Note: on 3.14+ modules added in 3.14 (e.g. ``annotationlib``,
  ``compression``) are also removed by name below; any other newer addition would slip through
  this list, but vermin (also run by the preflight) still reports it.
* Upload rules (the Robotarium user guide, §1.3: "upload the associated experiment file(s)";
  files only, no folders): flat files only, these extensions.
"""

from __future__ import annotations

import sys

#: Distribution name -> version on the server (libraries.txt, 2026-03), in that file's order.
SERVER_PACKAGES: dict[str, str] = {
    "certifi": "2026.1.4",
    "charset-normalizer": "3.4.4",
    "cloudpickle": "3.1.2",
    "cmake": "4.2.1",
    "contourpy": "1.3.2",
    "cuda-bindings": "12.9.4",
    "cuda-pathfinder": "1.3.3",
    "cvxopt": "1.3.2",
    "cycler": "0.12.1",
    "exceptiongroup": "1.3.1",
    "filelock": "3.20.3",
    "fonttools": "4.61.1",
    "fsspec": "2026.1.0",
    "graphviz": "0.21",
    "gtsam-develop": "4.3a1.dev202602010443",
    "gym": "0.26.2",
    "gym-notices": "0.1.0",
    "idna": "3.11",
    "importlib_metadata": "8.7.1",
    "iniconfig": "2.3.0",
    "Jinja2": "3.1.6",
    "joblib": "1.5.3",
    "kiwisolver": "1.4.9",
    "lit": "18.1.8",
    "MarkupSafe": "3.0.3",
    "matplotlib": "3.10.8",
    "mpmath": "1.3.0",
    "networkx": "3.4.2",
    "numpy": "2.2.6",
    "nvidia-cublas-cu11": "11.11.3.6",
    "nvidia-cublas-cu12": "12.8.4.1",
    "nvidia-cuda-cupti-cu11": "11.8.87",
    "nvidia-cuda-cupti-cu12": "12.8.90",
    "nvidia-cuda-nvrtc-cu11": "11.8.89",
    "nvidia-cuda-nvrtc-cu12": "12.8.93",
    "nvidia-cuda-runtime-cu11": "11.8.89",
    "nvidia-cuda-runtime-cu12": "12.8.90",
    "nvidia-cudnn-cu11": "9.10.2.21",
    "nvidia-cudnn-cu12": "9.10.2.21",
    "nvidia-cufft-cu11": "10.9.0.58",
    "nvidia-cufft-cu12": "11.3.3.83",
    "nvidia-cufile-cu12": "1.13.1.3",
    "nvidia-curand-cu11": "10.3.0.86",
    "nvidia-curand-cu12": "10.3.9.90",
    "nvidia-cusolver-cu11": "11.4.1.48",
    "nvidia-cusolver-cu12": "11.7.3.90",
    "nvidia-cusparse-cu11": "11.7.5.86",
    "nvidia-cusparse-cu12": "12.5.8.93",
    "nvidia-cusparselt-cu12": "0.7.1",
    "nvidia-nccl-cu11": "2.21.5",
    "nvidia-nccl-cu12": "2.27.5",
    "nvidia-nvjitlink-cu12": "12.8.93",
    "nvidia-nvshmem-cu12": "3.4.5",
    "nvidia-nvtx-cu11": "11.8.86",
    "nvidia-nvtx-cu12": "12.8.90",
    "opencv-python": "4.13.0.90",
    "packaging": "26.0",
    "pendulum": "3.1.0",
    "pillow": "12.1.0",
    "pluggy": "1.6.0",
    "Pygments": "2.19.2",
    "pyocclient": "0.6",
    "pyparsing": "3.3.2",
    "pytest": "9.0.2",
    "python-dateutil": "2.9.0.post0",
    "pytzdata": "2020.1",
    "PyYAML": "6.0.3",
    "requests": "2.32.5",
    "scikit-learn": "1.7.2",
    "scipy": "1.15.3",
    "shapely": "2.1.2",
    "six": "1.17.0",
    "sympy": "1.14.0",
    "threadpoolctl": "3.6.0",
    "tomli": "2.4.0",
    "torch": "2.10.0",
    "torchaudio": "2.10.0",
    "torchvision": "0.25.0",
    "triton": "3.6.0",
    "typing_extensions": "4.15.0",
    "tzdata": "2025.3",
    "urllib3": "2.6.3",
    "zipp": "3.23.0",
}

#: Distributions whose top-level import names differ from the distribution name.
IMPORT_NAMES: dict[str, tuple[str, ...]] = {
    "charset-normalizer": ("charset_normalizer",),
    "cuda-bindings": ("cuda",),
    "cuda-pathfinder": ("cuda",),
    "fonttools": ("fontTools",),
    "gtsam-develop": ("gtsam", "gtsam_unstable"),
    "Jinja2": ("jinja2",),
    "MarkupSafe": ("markupsafe",),
    "matplotlib": ("matplotlib", "mpl_toolkits", "pylab"),
    "opencv-python": ("cv2",),
    "pillow": ("PIL",),
    "Pygments": ("pygments",),
    "pyocclient": ("owncloud",),
    "pytest": ("pytest", "_pytest", "py"),
    "python-dateutil": ("dateutil",),
    "PyYAML": ("yaml", "_yaml"),
    "scikit-learn": ("sklearn",),
}

#: What the server supplies itself: the simulator package (never upload it, guide §1.3.2 step 3).
SERVER_SUPPLIED: tuple[str, ...] = ("rps",)

#: Modules of rps 2.1.0 (github.com/robotarium/robotarium_python_simulator, commit b23069e).
RPS_MODULES: tuple[str, ...] = (
    "rps",
    "rps.robotarium",
    "rps.robotarium_abc",
    "rps.utilities",
    "rps.utilities.barrier_certificates",
    "rps.utilities.controllers",
    "rps.utilities.graph",
    "rps.utilities.misc",
    "rps.utilities.sensors",
    "rps.utilities.transformations",
    "rps.patch_creation",
    "rps.patch_creation.gternal_patch",
)

#: Server Python version (inferred, UNVERIFIED; see the module docstring).
SERVER_PYTHON: tuple[int, int] = (3, 10)

#: File types the Robotarium accepts (S-MARBLER; UNVERIFIED against the live site). No folders.
ALLOWED_EXTENSIONS: tuple[str, ...] = (
    ".m",
    ".jpg",
    ".jpeg",
    ".png",
    ".gif",
    ".tiff",
    ".bmp",
    ".py",
    ".mat",
    ".npy",
    ".mexa64",
)

#: One Robotarium iteration [s] (rps ``TIME_STEP``).
TIME_STEP = 0.033
#: The verifier flags a run longer than this many times the declared duration (MATLAB verifier).
DURATION_FACTOR = 1.5
#: Robots allowed on hardware (guide §2.6) and in simulation (rps asserts 0 <= N <= 50).
MAX_ROBOTS_HARDWARE = 20
MAX_ROBOTS_SIMULATION = 50

#: Well-known packages an upload may reach for, with what to use on the server instead.
MISSING_HINTS: dict[str, str] = {
    "cvxpy": "solve the QP with cvxopt (cvxopt 1.3.2 is there) or scipy.optimize",
    "clarabel": "solve the QP with cvxopt (cvxopt 1.3.2 is there)",
    "osqp": "solve the QP with cvxopt (cvxopt 1.3.2 is there)",
    "quadprog": "solve the QP with cvxopt (cvxopt 1.3.2 is there)",
    "qpsolvers": "solve the QP with cvxopt (cvxopt 1.3.2 is there)",
    "ecos": "solve the problem with cvxopt (cvxopt 1.3.2 is there)",
    "scs": "solve the problem with cvxopt (cvxopt 1.3.2 is there)",
    "pandas": "use numpy structured arrays (np.save to .npy)",
    "jax": "use numpy (or torch 2.10.0, which the server has)",
    "rps_shim": "guard it: try: import rps ... except ImportError: (the local fallback)",
    "stl_cbf": "bundle it: python -m rps_shim bundle main.py --out upload/",
}

# Differences of sys.stdlib_module_names, measured on CPython 3.10.13, 3.11.7, 3.12.1, 3.13.0.
_ADDED_AFTER_3_10: frozenset[str] = frozenset(
    {
        "tomllib", "_tokenize", "_typing",  # 3.11
        "_pydatetime", "_pylong", "_sha2",  # 3.12
        "_android_support", "_colorize", "_interpchannels", "_interpqueues", "_interpreters",
        "_ios_support", "_opcode_metadata", "_pyrepl", "_suggestions", "_sysconfig", "_wmi",  # 3.13
        "annotationlib", "compression", "_zstd",  # 3.14 (from its "What's new"; not measured)
    }
)  # fmt: skip
_REMOVED_AFTER_3_10: frozenset[str] = frozenset(
    {
        "binhex",  # 3.11
        "_bootsubprocess", "_sha256", "_sha512", "asynchat", "asyncore", "distutils", "imp",
        "smtpd",  # 3.12
        "_crypt", "_msi", "aifc", "audioop", "cgi", "cgitb", "chunk", "crypt", "imghdr",
        "lib2to3", "mailcap", "msilib", "nis", "nntplib", "ossaudiodev", "pipes", "sndhdr",
        "spwd", "sunau", "telnetlib", "uu", "xdrlib",  # 3.13
    }
)  # fmt: skip


def stdlib_modules() -> frozenset[str]:
    """Top-level module names of the Python 3.10 standard library (see the module docstring)."""
    names = frozenset(sys.stdlib_module_names)  # Python >= 3.10
    if sys.version_info[:2] == SERVER_PYTHON:
        return names
    return (names - _ADDED_AFTER_3_10) | _REMOVED_AFTER_3_10


def added_after_3_10(name: str) -> bool:
    """True if ``name`` is a standard-library module that Python 3.10 does not have yet."""
    return name in _ADDED_AFTER_3_10


def server_import_names() -> dict[str, str]:
    """Top-level import name -> ``"distribution version"`` for every server package."""
    out: dict[str, str] = {}
    for dist, version in SERVER_PACKAGES.items():
        for name in IMPORT_NAMES.get(dist, (dist.replace("-", "_"),)):
            if dist.startswith("nvidia-"):
                name = "nvidia"
            out.setdefault(name, f"{dist} {version}")
    return out


def describe_server_packages() -> str:
    """The server's packages as one line for messages (CUDA wheels folded into one entry)."""
    parts = [
        f"{dist} {version}"
        for dist, version in SERVER_PACKAGES.items()
        if not dist.startswith(("nvidia-", "cuda-"))
    ]
    return ", ".join(parts) + ", and the CUDA runtime wheels (nvidia-*, cuda-*)"
