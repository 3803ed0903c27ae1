"""Command line of the shim: ``python -m rps_shim {run,bundle,verify} ...``.

Each subcommand lives in its own module with a ``main(argv) -> int`` entry point.
"""

from __future__ import annotations

import sys

_COMMANDS = {
    "run": ("rps_shim.runner", "run a Robotarium script against the shim"),
    "bundle": ("rps_shim.bundle", "write the flat upload set for the Robotarium"),
    "verify": ("rps_shim.preflight", "check an upload set as the Robotarium server would"),
}


def _usage() -> str:
    lines = ["usage: python -m rps_shim COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<8} {help_}" for name, (_, help_) in _COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Dispatch to the subcommand's ``main``; returns its exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in _COMMANDS:
        print(f"unknown command {name!r}; expected one of {sorted(_COMMANDS)}\n", file=sys.stderr)
        print(_usage(), file=sys.stderr)
        return 2
    import importlib

    module = importlib.import_module(_COMMANDS[name][0])
    return int(module.main(rest))


if __name__ == "__main__":
    sys.exit(main())
