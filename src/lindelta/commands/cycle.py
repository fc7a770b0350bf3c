"""``lindelta cycle``: minimum pick-and-place cycle time against payload."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser(
        "cycle",
        description="Minimum cycle time and picks per minute of the pick-and-place cycle "
                    "against payload, under the actuators' force and speed limits.")
    p.add_argument("config", help="TOML file: [robot], [actuators], [cycle], optional "
                                  "[transmission]")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--verify", action="store_true",
                   help="also play the cycle of every payload on the MuJoCo plant under CTC and "
                        "report its peak force and tracking error (exit status 1 and "
                        "\"complete\": false if one is outside the documented tolerance)")
    p.add_argument("--force", action="store_true", help="overwrite earlier lindelta results")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..cycle import run as run_cycle

    return run_cycle(args)
