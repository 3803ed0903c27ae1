"""The mirrored surface: every public rps 2.1.0 function with its parameter names and defaults,
the closures' parameters, the star-import names, the ``rps`` alias and the runner.

The tables were read from rps 2.1.0 (robotarium/robotarium_python_simulator b23069e).
"""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import rps_shim

REQ = inspect.Parameter.empty
PI = np.pi

# (module, function, [(parameter, default or REQ), ...])
FUNCTIONS = [
    ("barrier_certificates", "create_si_barrier_certificate",
     [("safety_radius", 0.15), ("barrier_gain", 100.0), ("magnitude_limit", 0.2)]),
    ("barrier_certificates", "create_si_barrier_certificate_with_boundary",
     [("safety_radius", 0.15), ("barrier_gain", 100.0), ("magnitude_limit", 0.2),
      ("boundary_points", None)]),
    ("barrier_certificates", "create_uni_barrier_certificate",
     [("barrier_gain", 100.0), ("safety_radius", 0.15), ("projection_distance", 0.05),
      ("velocity_magnitude_limit", 0.2)]),
    ("barrier_certificates", "create_uni_barrier_certificate_with_boundary",
     [("safety_radius", 0.12), ("barrier_gain", 150.0), ("projection_distance", 0.03),
      ("velocity_magnitude_limit", 0.2), ("boundary_points", None)]),
    ("controllers", "create_pose_controller_clf",
     [("approach_angle_gain", 1), ("desired_angle_gain", 2.7), ("rotation_error_gain", 1),
      ("wheel_velocity_limit", 10.0), ("wheel_radius", 0.016), ("base_length", 0.105)]),
    ("controllers", "create_pose_controller_hybrid",
     [("linear_velocity_gain", 0.8), ("angular_velocity_limit", PI),
      ("velocity_magnitude_limit", 0.15), ("position_error", 0.03), ("position_epsilon", 0.01),
      ("rotation_error", 0.05)]),
    ("controllers", "create_pose_parking_controller_clf",
     [("approach_angle_gain", 1), ("desired_angle_gain", 2.7), ("rotation_error_gain", 1),
      ("wheel_velocity_limit", 10.0), ("wheel_radius", 0.016), ("base_length", 0.105),
      ("position_error", 0.05), ("rotation_error", 0.2)]),
    ("controllers", "create_pose_parking_controller_hybrid",
     [("linear_velocity_gain", 0.8), ("angular_velocity_limit", PI),
      ("velocity_magnitude_limit", 0.15), ("position_error", 0.05), ("position_epsilon", 0.01),
      ("rotation_error", 0.2)]),
    ("controllers", "create_si_position_controller",
     [("x_velocity_gain", 0.8), ("y_velocity_gain", 0.8), ("velocity_magnitude_limit", 0.15)]),
    ("controllers", "create_uni_position_controller",
     [("x_velocity_gain", 0.8), ("y_velocity_gain", 0.8), ("velocity_magnitude_limit", 0.15),
      ("projection_distance", 0.03)]),
    ("transformations", "create_si_to_uni_dynamics",
     [("linear_velocity_gain", 1), ("angular_velocity_limit", PI)]),
    ("transformations", "create_si_to_uni_dynamics_with_backwards_motion",
     [("linear_velocity_gain", 1), ("angular_velocity_limit", PI)]),
    ("transformations", "create_si_to_uni_mapping", [("projection_distance", 0.05)]),
    ("transformations", "create_uni_to_si_mapping", [("projection_distance", 0.05)]),
    ("misc", "create_at_pose", [("position_error", 0.05), ("rotation_error", 0.2)]),
    ("misc", "create_at_position", [("position_error", 0.05)]),
    ("misc", "determine_font_size", [("robotarium_instance", REQ), ("font_height_meters", REQ)]),
    ("misc", "generate_initial_poses", [("N", REQ), ("width", 3.0), ("height", 1.0)]),
    ("misc", "generate_random_poses",
     [("N", REQ), ("spacing", 0.5), ("width", 3.0), ("height", 1.8)]),
    ("misc", "generate_random_positions",
     [("N", REQ), ("spacing", 0.5), ("width", 3.0), ("height", 1.8)]),
    ("misc", "rotation_matrix", [("theta", REQ)]),
    ("misc", "unique_filename", [("file_name", REQ)]),
    ("graph", "completeGL", [("n", REQ)]),
    ("graph", "cycleGL", [("n", REQ)]),
    ("graph", "delta_disk_neighbors", [("poses", REQ), ("agent", REQ), ("delta", REQ)]),
    ("graph", "lineGL", [("n", REQ)]),
    ("graph", "randomGL", [("v", REQ), ("e", REQ)]),
    ("graph", "random_connectedGL", [("v", REQ), ("e", REQ)]),
    ("graph", "topological_neighbors", [("L", REQ), ("agent", REQ)]),
    ("sensors", "simulate_distance_sensors",
     [("poses", REQ), ("obstacles", REQ), ("distance_sensors_orientation", REQ),
      ("robot_diameter", REQ), ("robot_center_offset", REQ), ("distance_sensor_range", REQ),
      ("distance_sensor_error", REQ), ("distance_sensor_dropout_prob", REQ),
      ("distance_sensor_outlier_prob", REQ)]),
    ("sensors", "simulate_distance_sensors_without_robots",
     [("poses", REQ), ("obstacles", REQ), ("distance_sensors_orientation", REQ),
      ("distance_sensor_range", REQ), ("distance_sensor_error", REQ),
      ("distance_sensor_dropout_prob", REQ), ("distance_sensor_outlier_prob", REQ)]),
]  # fmt: skip

# (module, factory, closure parameters [(name, default or REQ)]); one closure, or the two of a pair
CLOSURES = [
    ("barrier_certificates", "create_si_barrier_certificate", [[("dxi", REQ), ("x", REQ)]]),
    ("barrier_certificates", "create_si_barrier_certificate_with_boundary",
     [[("dxi", REQ), ("x", REQ)]]),
    ("barrier_certificates", "create_uni_barrier_certificate", [[("dxu", REQ), ("x", REQ)]]),
    ("barrier_certificates", "create_uni_barrier_certificate_with_boundary",
     [[("dxu", REQ), ("x", REQ), ("obstacles", None)]]),
    ("controllers", "create_si_position_controller", [[("states", REQ), ("poses", REQ)]]),
    ("controllers", "create_uni_position_controller", [[("states", REQ), ("poses", REQ)]]),
    ("controllers", "create_pose_controller_clf", [[("states", REQ), ("poses", REQ)]]),
    ("controllers", "create_pose_controller_hybrid",
     [[("states", REQ), ("poses", REQ), ("in_approach_state", None)]]),
    ("controllers", "create_pose_parking_controller_clf", [[("states", REQ), ("poses", REQ)]]),
    ("controllers", "create_pose_parking_controller_hybrid", [[("states", REQ), ("poses", REQ)]]),
    ("transformations", "create_si_to_uni_dynamics", [[("dxi", REQ), ("states", REQ)]]),
    ("transformations", "create_si_to_uni_dynamics_with_backwards_motion",
     [[("dxi", REQ), ("states", REQ)]]),
    ("transformations", "create_si_to_uni_mapping",
     [[("dxi", REQ), ("states", REQ)], [("states", REQ)]]),
    ("transformations", "create_uni_to_si_mapping",
     [[("dxu", REQ), ("states", REQ)], [("uni_states", REQ), ("si_states", REQ)]]),
    ("misc", "create_at_pose", [[("states", REQ), ("poses", REQ)]]),
    ("misc", "create_at_position", [[("states", REQ), ("positions", REQ)]]),
]  # fmt: skip

ROBOTARIUM_METHODS = {
    "get_poses": [], "set_velocities": ["ids", "velocities"], "step": [], "debug": [],
    "initialize": ["initial_conditions"], "get_distances": [], "get_distance_endpoints": [],
    "get_accelerations": [], "get_gyros": [], "get_magnetic_fields": [], "get_orientations": [],
    "get_encoders": [], "robot_colormap": [], "simulate_encoder_readings": [],
    "simulate_accelerations": [], "simulate_gyros": [], "simulate_magnetometers": [],
    "simulate_orientations": [],
}  # fmt: skip

# Public names `from rps.utilities.<module> import *` gives on rps 2.1.0 (functions only).
STAR_FUNCTIONS = {
    "barrier_certificates": {
        "create_si_barrier_certificate", "create_si_barrier_certificate_with_boundary",
        "create_uni_barrier_certificate", "create_uni_barrier_certificate_with_boundary",
        "create_si_to_uni_mapping", "create_uni_to_si_mapping", "matrix", "sparse", "qp",
        "options", "np", "math", "warnings",
    },
    "controllers": {
        "create_pose_controller_clf", "create_pose_controller_hybrid",
        "create_pose_parking_controller_clf", "create_pose_parking_controller_hybrid",
        "create_si_position_controller", "create_uni_position_controller",
        "create_si_to_uni_dynamics", "create_si_to_uni_dynamics_with_backwards_motion",
        "create_si_to_uni_mapping", "create_uni_to_si_mapping", "np",
    },
    "misc": {
        "ARobotarium", "NDArray", "create_at_pose", "create_at_position", "datetime",
        "determine_font_size", "generate_initial_poses", "generate_random_poses",
        "generate_random_positions", "np", "random", "rotation_matrix", "unique_filename",
    },
    "graph": {
        "completeGL", "cycleGL", "delta_disk_neighbors", "lineGL", "np", "randomGL",
        "random_connectedGL", "topological_neighbors",
    },
}  # fmt: skip


def signature_table(fn):
    return [(p.name, p.default) for p in inspect.signature(fn).parameters.values()]


@pytest.mark.parametrize(("module", "name", "params"), FUNCTIONS, ids=[f[1] for f in FUNCTIONS])
def test_public_function_has_rps_parameters_and_defaults(module, name, params):
    fn = getattr(importlib.import_module(f"rps_shim.utilities.{module}"), name)
    assert signature_table(fn) == params


def test_table_covers_every_public_function_of_the_shim_modules():
    listed = {(m, n) for m, n, _ in FUNCTIONS}
    for module in {m for m, _, _ in FUNCTIONS}:
        mod = importlib.import_module(f"rps_shim.utilities.{module}")
        own = {
            n
            for n, f in inspect.getmembers(mod, inspect.isfunction)
            if f.__module__ == mod.__name__ and not n.startswith("_")
        }
        assert own == {n for m, n in listed if m == module}, module


def _call_factory(module, name):
    return getattr(importlib.import_module(f"rps_shim.utilities.{module}"), name)()


@pytest.mark.parametrize(("module", "name", "closures"), CLOSURES, ids=[c[1] for c in CLOSURES])
def test_returned_closures_have_rps_parameters(module, name, closures):
    made = _call_factory(module, name)
    made = made if isinstance(made, tuple) else (made,)
    assert [signature_table(fn) for fn in made] == closures


def test_robotarium_methods_and_keyword_only_constructor():
    from rps_shim.robotarium import Robotarium

    for method, params in ROBOTARIUM_METHODS.items():
        assert list(inspect.signature(getattr(Robotarium, method)).parameters)[1:] == params
    init = inspect.signature(Robotarium.__init__).parameters
    assert [p.kind for p in init.values()] == [
        inspect.Parameter.POSITIONAL_OR_KEYWORD,
        inspect.Parameter.VAR_KEYWORD,
    ]


@pytest.mark.parametrize("module", sorted(STAR_FUNCTIONS))
def test_star_import_gives_rps_names(module):
    namespace: dict = {}
    exec(f"from rps_shim.utilities.{module} import *", namespace)
    public = {n for n in namespace if not n.startswith("_")}
    assert STAR_FUNCTIONS[module] <= public


# -------------------------------------------------------------- alias, runner


def run_python(code: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    root = Path(__file__).resolve().parents[2]
    return subprocess.run(
        [sys.executable, *args, "-c", code] if code else [sys.executable, *args],
        cwd=cwd or root,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PATH": "/usr/bin:/bin", "MPLBACKEND": "Agg", "PYTHONPATH": str(root)},
    )


def test_alias_resolves_rps_to_the_shim_modules():
    code = textwrap.dedent(
        """
        import rps_shim
        rps_shim.install_rps_alias(); rps_shim.install_rps_alias()  # idempotent
        import rps.robotarium as robotarium
        import rps.utilities.barrier_certificates as bc
        from rps.utilities.misc import *
        import rps_shim.robotarium, rps_shim.utilities.barrier_certificates as sbc
        assert robotarium is rps_shim.robotarium and bc is sbc
        assert robotarium.Robotarium is rps_shim.robotarium.Robotarium
        assert callable(generate_random_poses) and callable(create_at_pose)
        assert rps_shim.robotarium.__spec__.name == "rps_shim.robotarium"
        import sys; print(sum(isinstance(f, rps_shim._alias.RpsAliasFinder) for f in sys.meta_path))
        """
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "1"


def test_main_py_fallback_pattern_works_without_rps():
    code = textwrap.dedent(
        """
        try:
            import rps.robotarium as robotarium
            print("real rps")
        except ImportError:
            from rps_shim import install_rps_alias
            install_rps_alias()
            import rps.robotarium as robotarium
            print("shim", robotarium.__name__)
        """
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "shim rps_shim.robotarium"


def test_use_shim_if_rps_missing(tmp_path):
    code = (
        "import rps_shim; print(rps_shim.use_shim_if_rps_missing()); "
        "import rps; print(rps.__name__)"
    )
    assert run_python(code).stdout.split() == ["True", "rps_shim"]
    # With a (fake) real rps on the path the call changes nothing.
    (tmp_path / "rps").mkdir()
    (tmp_path / "rps" / "__init__.py").write_text("REAL = True\n")
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r}); import rps_shim; "
        "print(rps_shim.use_shim_if_rps_missing()); import rps; print(rps.__name__, rps.REAL)"
    )
    assert run_python(code).stdout.split() == ["False", "rps", "True"]


SCRIPT = """
import sys
import numpy as np
import rps.robotarium as robotarium
from rps.utilities.barrier_certificates import *
from rps.utilities.controllers import *
from rps.utilities.misc import *

N = 2
initial_conditions = np.array([[-0.5, 0.5], [0.0, 0.0], [0.0, np.pi]])
r = robotarium.Robotarium(number_of_robots=N, show_figure=True,
                          initial_conditions=initial_conditions, sim_in_real_time=True)
controller = create_pose_controller_hybrid()
barrier = create_uni_barrier_certificate_with_boundary()
goal = np.array([[0.5, -0.5], [0.0, 0.0], [0.0, np.pi]])
x = r.get_poses()
r.step()
for _ in range(int(sys.argv[1])):
    x = r.get_poses()
    r.set_velocities(np.arange(N), barrier(controller(x, goal), x))
    r.step()
print("figure:", hasattr(r, "_fig"), "args:", sys.argv[2:])
print("start", x[0].round(6).tolist())
r.debug()
"""


def test_runner_executes_an_rps_style_script(tmp_path):
    script = tmp_path / "experiment.py"
    script.write_text(SCRIPT)
    args = ["-m", "rps_shim", "run", str(script), "--headless", "--seed", "5", "--", "150", "x"]
    first = run_python("", *args)
    assert first.returncode == 0, first.stderr
    lines = first.stdout.splitlines()
    assert lines[0] == "Initializing 2 robots to initial conditions..."
    assert lines[1] == "At initial conditions... Starting Experiment"
    assert "figure: True args: ['x']" in lines  # --headless keeps the figure objects
    assert any(line.startswith("Your simulation took approximately") for line in lines)
    # seeded: a second run prints exactly the same
    assert run_python("", *args).stdout == first.stdout


def test_runner_reports_script_exit_code_and_missing_script(tmp_path):
    script = tmp_path / "fail.py"
    script.write_text("import sys; sys.exit(3)\n")
    assert run_python("", "-m", "rps_shim", "run", str(script)).returncode == 3
    missing = run_python("", "-m", "rps_shim", "run", str(tmp_path / "nope.py"))
    assert missing.returncode == 2 and "no such script" in missing.stderr
    folder = run_python("", "-m", "rps_shim", "run", str(tmp_path))
    assert folder.returncode == 2
    assert folder.stderr == (
        f"rps_shim run: {str(tmp_path)!r}: is a folder, not a script; give the .py file\n"
    )


def test_seed_rejects_bad_values():
    with pytest.raises(ValueError, match="non-negative int"):
        rps_shim.seed(-1)
    with pytest.raises(ValueError, match="non-negative int"):
        rps_shim.seed(1.5)  # type: ignore[arg-type]


def test_rps_names_outside_the_utilities():
    code = textwrap.dedent(
        """
        import rps_shim; rps_shim.install_rps_alias()
        import rps.__version__, rps.patch_creation.gternal_patch as gp
        from rps.robotarium_abc import *
        from rps.utilities.barrier_certificates import _solve_qp
        import matplotlib.pyplot, matplotlib.patches, matplotlib.lines
        assert plt is matplotlib.pyplot and patches is matplotlib.patches
        assert Line2D is matplotlib.lines.Line2D and gternal_patch is gp.gternal_patch
        assert GTERNALRobotPatch is gp.GTERNALRobotPatch and callable(_solve_qp)
        data = gp.gternal_patch()
        assert len(data.faces) == len(data.colors) == 4 and data.vertices.shape[1] == 2
        fig = plt.figure(); robot = GTERNALRobotPatch(fig.add_subplot(), [0.1, 0.2, 1.0], data)
        robot.set_pose([0.3, -0.2, 2.0]); robot.set_led([255, 0, 0]); robot.set_zorder(3)
        print(rps.__version__.__version__)
        """
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "2.1.0"


def test_runner_imports_siblings_through_rps_examples(tmp_path):
    # A script inside an rps package tree (as rps ships its examples) imports a sibling module
    # as rps.examples.<...>: the shim has no such module, the alias finds it in that tree.
    pkg = tmp_path / "rps" / "examples" / "demo"
    pkg.mkdir(parents=True)
    for folder in (tmp_path / "rps", tmp_path / "rps" / "examples", pkg):
        (folder / "__init__.py").write_text("")
    (pkg / "helper.py").write_text("ANSWER = 42\n")
    (pkg / "main.py").write_text(
        "from rps.examples.demo.helper import ANSWER\n"
        "import rps.robotarium\n"
        "print(ANSWER, rps.robotarium.__name__)\n"
    )
    done = run_python("", "-m", "rps_shim", "run", str(pkg / "main.py"), "--headless")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["42", "rps_shim.robotarium"]


STEP_SCRIPT = """
import numpy as np
import rps.robotarium as robotarium
r = robotarium.Robotarium(number_of_robots=1, initial_conditions=np.zeros((3, 1)),
                          skip_initialization=True, show_figure=True)
k = 0
try:
    while True:  # never ends by itself
        r.get_poses()
        r.set_velocities(np.arange(1), np.array([[0.3], [0.0]]))  # beyond the wheel limit
        r.step()
        k += 1
except Exception:
    print("swallowed")  # the stop is not an Exception
"""


def test_runner_max_steps_stops_a_script_and_reports(tmp_path):
    script = tmp_path / "forever.py"
    script.write_text(STEP_SCRIPT)
    root = Path(__file__).resolve().parents[2]

    def run(limit):
        return subprocess.run(
            [sys.executable, "-m", "rps_shim", "run", str(script), "--headless"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=120,
            env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(root), "RPS_SHIM_MAX_STEPS": limit},
        )

    done = run("25")
    assert done.returncode == 0, done.stderr
    assert "swallowed" not in done.stdout
    assert "WARNING: 25 out of 25 (~100%) timesteps" in done.stdout  # 25 steps, all beyond
    assert "stopped after 25 experiment steps (RPS_SHIM_MAX_STEPS=25)" in done.stderr
    bad = run("zero")
    assert bad.returncode == 2 and "RPS_SHIM_MAX_STEPS must be a positive integer" in bad.stderr


def test_fallback_modules_leave_with_the_alias(tmp_path):
    from rps_shim import _alias

    pkg = tmp_path / "rps" / "examples"
    pkg.mkdir(parents=True)
    for folder in (tmp_path / "rps", pkg):
        (folder / "__init__.py").write_text("")
    (pkg / "sibling.py").write_text("VALUE = 7\n")
    assert _alias.rps_folder_of(str(pkg / "script.py")) == str(tmp_path / "rps")
    assert _alias.rps_folder_of(str(tmp_path / "elsewhere.py")) is None
    _alias.install_rps_alias()
    _alias.add_fallback_root(str(tmp_path / "rps"))
    try:
        sibling = importlib.import_module("rps.examples.sibling")
        assert sibling.VALUE == 7 and sibling.__name__ == "rps.examples.sibling"
        assert importlib.import_module("rps.robotarium").__name__ == "rps_shim.robotarium"
    finally:
        _alias.uninstall_rps_alias()
    assert not [name for name in sys.modules if name == "rps" or name.startswith("rps.")]
