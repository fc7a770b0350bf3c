"""``lindelta export-mjcf``: the generated MuJoCo model (MJCF XML)."""

from __future__ import annotations

from pathlib import Path

from . import EXIT_OK
from ._outputs import refuse_existing_file


def add_parser(sub):
    p = sub.add_parser("export-mjcf")
    p.add_argument("--out", required=True, metavar="robot.xml")
    p.add_argument("--config", metavar="CONFIG.toml",
                   help="take the robot from this file's [robot] table (a robot-only file "
                        "is enough; default Table I)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing file written by 'lindelta export-mjcf' (never "
                        "another file)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..params import RobotParams

    out = Path(args.out)
    robot = RobotParams.paper()
    if args.config:
        from ..config import load_robot

        robot = load_robot(args.config)
    refuse_existing_file(out, args.force, "mjcf")
    from ..plants.mujoco import export_mjcf

    export_mjcf(robot, out)
    print(f"wrote {out}")
    return EXIT_OK
