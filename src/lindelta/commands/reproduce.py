"""``lindelta reproduce``: the paper's CTC and PID runs, Table III, Figures 4-7."""

from __future__ import annotations

from . import EXIT_OK


def add_parser(sub):
    from ..plants import PLANTS  # the registry, its built-ins declared: no plant imported

    p = sub.add_parser("reproduce")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    # the names of the registry, not its modules: listing them imports nothing
    p.add_argument("--plant", choices=sorted(PLANTS.declared()), default="mujoco",
                   help="simulated plant (default: mujoco)")
    p.add_argument("--force", action="store_true",
                   help="overwrite lindelta's own results in DIR (never other files)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..experiments.reproduce import format_table, reproduce, table_results

    results = reproduce(args.out, plant=args.plant, force=args.force)
    print(format_table(table_results(results)))
    return EXIT_OK
