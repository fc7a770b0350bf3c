"""The ``commands`` family of the hostile campaign: every subcommand beside
``simulate`` and ``sweep`` (which have their own families), in-process.

Each case takes a valid input of one command (an example file, a planned
calibration CSV, a short simulate output, a log) and spoils it: hostile
values in its tables, unknown and misspelt keys, deleted keys, wrong table
types, text damage (empty, binary, BOM, control characters, truncation), a
missing path, a directory; hostile CSV cells and headers; a result directory
with files deleted or corrupted; hostile option values. About one case in
five keeps the input valid (with a shortened run), so the outcome "complete"
is exercised too. With ``--force`` the user's own files are planted in the
output directory first and must come back byte-identical.

The outcome rules are the campaign's (``common.classify_exit``): exit 2 with
one ``lindelta: error:`` line is ``refused``; exit 0 must leave strict JSON
where the command writes JSON and no ``RUNNING``; a traceback, a warning,
more than one line on stderr or a lost user file is a failure.
"""

from __future__ import annotations

import copy
import json
import random
import shutil
import tomllib
from pathlib import Path

from common import (EXAMPLES, classify_exit, error_line, lost_user_files, outcome,
                    plant_user_files, strict_json, toml_dumps)

#: (command, input file under examples/, tables the mutations aim at)
FILE_COMMANDS = {
    "workspace": ("printer_delta.toml", ("robot",)),
    "cycle": ("pick_and_place.toml", ("robot", "actuators", "cycle")),
    "excite": ("printer_delta.toml", ("robot",)),
    "calibrate-plan": ("printer_delta.toml", ("robot",)),
    "compare": ("compare_controllers.toml", ("compare", "base", "controllers", "scenarios")),
    "tune": ("tune_ctc.toml", ("tune", "base", "controller", "bounds", "scenario")),
    "export-mjcf": ("paper_ctc.toml", ("robot", "plant", "controller")),
}
CSV_COMMANDS = ("calibrate-fit", "calibrate-probe", "identify")
DIR_COMMANDS = ("plot", "animate")
COMMANDS = tuple(FILE_COMMANDS) + CSV_COMMANDS + DIR_COMMANDS

HOSTILE = [float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 5e-324, 0, -1, 1.5, -0.0,
           10 ** 400, "", "x", "\x07", "\u202e", True, [], [1, 2], [[1]], {"a": 1}, "nan",
           "1e3", 1e-12, 1e12, 3]
OPTION_VALUES = ["0", "-1", "1e9", "nan", "inf", "abc", "", "1", "2", "0.5", "1e-300", "3,1",
                 "--force", "\x07", "999999999999999999999"]
TEXT_KINDS = ("empty", "blank", "binary", "bom", "control", "truncated", "latin1", "missing",
              "directory", "dev-null")


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,), v


def _parent(d, path):
    for k in path[:-1]:
        d = d[k]
    return d


def _typo(rng, key: str) -> str:
    if len(key) < 2:
        return key + "x"
    i = rng.randrange(len(key) - 1)
    return rng.choice([key[:i] + key[i + 1] + key[i] + key[i + 2:], key[:i] + key[i + 1:],
                       key + "s", key.upper()])


def _mutate(rng, d: dict, tables) -> str:
    """One structural mutation of document ``d`` in place; its description."""
    leaves = list(_leaves(d))
    op = rng.choice(["set", "set", "set", "unknown", "del", "table", "nest"])
    if op == "set" and leaves:
        path, _ = rng.choice(leaves)
        val = copy.deepcopy(rng.choice(HOSTILE))
        _parent(d, path)[path[-1]] = val
        return f"set {'.'.join(map(str, path))} = {val!r:.60}"
    if op == "unknown" and leaves:
        path, _ = rng.choice(leaves)
        parent = _parent(d, path)
        parent[_typo(rng, str(path[-1]))] = 1.0
        return f"misspelt key beside {'.'.join(map(str, path))}"
    if op == "del" and leaves:
        path, _ = rng.choice(leaves)
        _parent(d, path).pop(path[-1], None)
        return f"delete {'.'.join(map(str, path))}"
    if op == "table":
        t = rng.choice(list(tables))
        val = rng.choice([3, "robot", [1, 2], [], True])
        d[t] = val
        return f"table {t} = {val!r}"
    if op == "nest" and leaves:
        path, cur = rng.choice(leaves)
        _parent(d, path)[path[-1]] = {str(path[-1]): cur}
        return f"nest {'.'.join(map(str, path))}"
    t = rng.choice(list(tables) + ["zzz"])
    d.setdefault(t, {}) if isinstance(d.get(t, {}), dict) else None
    if isinstance(d.get(t), dict):
        d[t]["zzz"] = 1
    return f"unknown key {t}.zzz"


def _shorten(command: str, d: dict) -> None:
    """Keep a valid run short: fewer payloads, short scenarios, small budgets."""
    if command == "cycle" and isinstance(d.get("cycle"), dict):
        d["cycle"]["payloads"] = [0.0, 0.5]
    if command in ("compare", "tune"):
        base = d.setdefault("base", {})
        if isinstance(base, dict):
            base.setdefault("simulation", {})
            if isinstance(base["simulation"], dict):
                base["simulation"]["duration"] = 0.3
        if command == "compare":
            if isinstance(d.get("compare"), dict):
                d["compare"]["window"] = 0.1
            for key in ("controllers", "scenarios"):
                if isinstance(d.get(key), dict):
                    d[key] = dict(list(d[key].items())[:2])
        if command == "tune" and isinstance(d.get("tune"), dict):
            d["tune"].update(popsize=4, maxiter=2)
            for k in ("window",):
                if k in d["tune"]:
                    d["tune"][k] = 0.1


def _text_damage(rng, kind: str, text: str, path: Path) -> str:
    """Write a damaged form of ``text`` at ``path``; returns the path to give."""
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "blank":
        path.write_text("\n \t\n")
    elif kind == "binary":
        path.write_bytes(bytes((i * 7919 + 13) % 256 for i in range(4096)))
    elif kind == "bom":
        path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    elif kind == "control":
        i = rng.randrange(max(1, len(text)))
        path.write_text(text[:i] + "\x00\x07" + text[i:], encoding="utf-8")
    elif kind == "truncated":
        path.write_text(text[:rng.randrange(max(1, len(text)))], encoding="utf-8")
    elif kind == "latin1":
        path.write_bytes(text.encode() + "\n# caf\u00e9 \u00b5m\n".encode("latin-1"))
    elif kind == "missing":
        return str(path.parent / "does-not-exist")
    elif kind == "directory":
        path.mkdir()
    elif kind == "dev-null":
        return "/dev/null"
    return str(path)


# --------------------------------------------------------------------------- #
# case generation
def gen_commands(rng, n):
    specs = []
    for i in range(n):
        command = COMMANDS[i % len(COMMANDS)]
        r = rng.random()
        mode = "valid" if r < 0.2 else "text" if r < 0.35 else "option" if r < 0.45 else "mutate"
        spec = {"i": i, "command": command, "mode": mode, "force": rng.random() < 0.5,
                "seed": rng.randrange(2 ** 31)}
        if mode == "text":
            spec["kind"] = rng.choice(TEXT_KINDS)
        if mode == "option":
            spec["value"] = rng.choice(OPTION_VALUES)
        specs.append(spec)
    return specs


# --------------------------------------------------------------------------- #
# inputs
def _file_input(spec, case_dir: Path, rng) -> tuple[str, str]:
    name, tables = FILE_COMMANDS[spec["command"]]
    text = (EXAMPLES / name).read_text()
    d = tomllib.loads(text)
    _shorten(spec["command"], d)
    desc = "valid (shortened)"
    if spec["mode"] == "mutate":
        descs = [_mutate(rng, d, tables) for _ in range(rng.randint(1, 3))]
        desc = "; ".join(descs)
    p = case_dir / name
    out_text = toml_dumps(d)
    if spec["mode"] == "text":
        return _text_damage(rng, spec["kind"], out_text, p), f"text damage {spec['kind']}"
    p.write_text(out_text, encoding="utf-8")
    return str(p), desc


def _csv_mutate(rng, text: str) -> tuple[str, str]:
    lines = text.splitlines()
    head = [i for i, ln in enumerate(lines) if not ln.startswith("#")]
    if not head:
        return text, "no rows"
    h = head[0]
    op = rng.choice(["cell", "cell", "cell", "header", "drop-col", "extra-col", "rows", "dup"])
    rows = head[1:]
    if op == "cell" and rows:
        j = rng.choice(rows)
        cells = lines[j].split(",")
        k = rng.randrange(len(cells))
        cells[k] = rng.choice(["nan", "inf", "-inf", "1e308", "", "x", "1e-320", "0x10", "1,2",
                               " 1", "\u00a01", "9" * 400, "-0"])
        lines[j] = ",".join(cells)
        return "\n".join(lines) + "\n", f"cell row {j} col {k} = {cells[k][:20]!r}"
    if op == "header":
        cells = lines[h].split(",")
        k = rng.randrange(len(cells))
        cells[k] = _typo(rng, cells[k])
        lines[h] = ",".join(cells)
        return "\n".join(lines) + "\n", f"header {cells[k]!r}"
    if op == "drop-col":
        k = rng.randrange(len(lines[h].split(",")))
        for j in [h] + rows:
            c = lines[j].split(",")
            lines[j] = ",".join(c[:k] + c[k + 1:])
        return "\n".join(lines) + "\n", f"column {k} dropped"
    if op == "extra-col":
        for j in [h] + rows:
            lines[j] += ",zz" if j == h else ",1"
        return "\n".join(lines) + "\n", "extra column"
    if op == "rows":
        keep = rng.choice([0, 1, 2])
        return "\n".join(lines[:h + 1 + keep]) + "\n", f"{keep} rows left"
    return "\n".join(lines + [lines[rows[0]]] * 3) + "\n" if rows else text, "duplicate rows"


def _csv_source(command: str, ctx) -> Path:
    return ctx["plan"] / ("plan_probe.csv" if command == "calibrate-probe" else "plan_full.csv") \
        if command.startswith("calibrate") else ctx["log"]


def _prepare(ctx, run_cli):
    """The valid inputs the CSV and directory commands start from (once)."""
    if "plan" in ctx:
        return
    work = Path(ctx["work"])
    plan = work / "commands-plan"
    if not (plan / "plan_full.csv").exists():
        rc, _, se, tb, _ = run_cli(["calibrate", "--plan", str(EXAMPLES / "printer_delta.toml"),
                                    "--out", str(plan), "--force"])
        if rc != 0:
            raise RuntimeError(f"calibration plan failed: {rc} {se} {tb}")
    ctx["plan"] = plan
    run = work / "commands-log"
    if not (run / "results.json").exists():
        rc, _, se, tb, _ = run_cli(["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                    str(run), "--force", "--set", "simulation.duration=1.0",
                                    "--set", "plant.type=\"rigid-rod\""])
        if rc != 0:
            raise RuntimeError(f"log run failed: {rc} {se} {tb}")
    ctx["run"] = run
    ctx["log"] = run / "timeseries.csv"


def _dir_input(spec, case_dir: Path, rng, ctx) -> tuple[str, str]:
    d = case_dir / "result"
    shutil.copytree(ctx["run"], d)
    if spec["mode"] in ("valid", "option"):
        return str(d), "valid result directory"
    files = sorted(p for p in d.rglob("*") if p.is_file())
    victim = rng.choice(files)
    op = rng.choice(["delete", "truncate", "binary", "json-nan", "marker"])
    if op == "delete":
        victim.unlink()
    elif op == "truncate":
        b = victim.read_bytes()
        victim.write_bytes(b[:rng.randrange(max(1, len(b)))])
    elif op == "binary":
        victim.write_bytes(bytes(range(256)) * 4)
    elif op == "json-nan" and (d / "results.json").exists():
        doc = json.loads((d / "results.json").read_text())
        doc["runs"] = rng.choice([{}, {"x": {"timeseries": "../../etc/passwd"}}, [1], None])
        (d / "results.json").write_text(json.dumps(doc))
        victim = d / "results.json"
    elif op == "marker":
        (d / ".lindelta-output").write_text("garbage\x00")
        victim = d / ".lindelta-output"
    return str(d), f"{op} {victim.relative_to(d)}"


# --------------------------------------------------------------------------- #
# running
def _argv(spec, inp: str, out: Path) -> list:
    c = spec["command"]
    opt = spec.get("value")
    if c == "calibrate-plan":
        argv = ["calibrate", "--plan", inp, "--out", str(out)]
    elif c in ("calibrate-fit", "calibrate-probe"):
        argv = ["calibrate", inp, "--config", str(EXAMPLES / "printer_delta.toml"), "--out",
                str(out), "--mode", "probe" if c == "calibrate-probe" else "full"]
        if opt is not None:
            argv += ["--noise", opt]
    elif c == "identify":
        argv = ["identify", inp, "--out", str(out), "--robot", str(EXAMPLES / "paper_ctc.toml")]
        if opt is not None:
            argv += ["--cutoff", opt]
    elif c == "export-mjcf":   # a file output: into --out's directory where it exists
        dest = out if out.is_dir() else out.parent
        argv = ["export-mjcf", "--out", str(dest / "robot.xml"), "--config", inp]
    elif c == "plot":
        argv = ["plot", inp, "--out", str(out)]
        if opt is not None:
            argv += ["--zoom", opt]
    elif c == "animate":
        dest = out if out.is_dir() else out.parent
        argv = ["animate", inp, "--out", str(dest / "anim.gif")]
        argv += ["--fps", opt if opt is not None else "5"]
    else:
        argv = [c, inp, "--out", str(out)]
        if c == "workspace":
            argv += ["--points", opt if opt is not None else "1000"]
        elif c == "excite":
            argv += ["--iterations", opt if opt is not None else "2", "--starts", "1"]
        elif c in ("compare", "tune"):
            argv += ["--workers", "0" if opt is None else opt]
        elif opt is not None:   # cycle: a second --out (argparse keeps the last)
            argv += ["--out", str(out / opt.replace("/", "_") or "x")]
    if spec["force"]:
        argv.append("--force")
    return argv


def run_commands(spec, case_dir: Path, ctx):
    from common import run_cli

    _prepare(ctx, run_cli)
    rng = random.Random(spec["seed"])
    c = spec["command"]
    if c in FILE_COMMANDS:
        inp, desc = _file_input(spec, case_dir, rng)
    elif c in CSV_COMMANDS:
        src = _csv_source(c, ctx).read_text()
        p = case_dir / "data.csv"
        if spec["mode"] == "text":
            inp, desc = _text_damage(rng, spec["kind"], src, p), f"text damage {spec['kind']}"
        else:
            text, desc = (src, "valid") if spec["mode"] in ("valid", "option") \
                else _csv_mutate(rng, src)
            p.write_text(text, encoding="utf-8")
            inp = str(p)
    else:
        inp, desc = _dir_input(spec, case_dir, rng, ctx)
        if spec["mode"] == "text":
            desc += " (result directory kept: text damage applies to files only)"
    out = case_dir / "out"
    sums = plant_user_files(out, rng, with_journal=False) if spec["force"] else {}
    if c == "export-mjcf" and spec["force"] and rng.random() < 0.5:
        (out / "robot.xml").write_text("<user's own file/>")   # not lindelta's: must survive
        import hashlib
        sums["robot.xml"] = hashlib.sha256(b"<user's own file/>").hexdigest()
    argv = _argv(spec, inp, out)
    rc, _, err, tb, warns = run_cli(argv)
    bad = classify_exit(rc, err, tb, warns)
    lost = lost_user_files(out, sums) if sums else []
    if lost:
        return outcome("files-lost", "; ".join(lost), exit=rc, input=desc, argv=argv[1:])
    if bad is not None:
        bad.update(exit=rc, input=desc, argv=argv[1:])
        return bad
    if (out / "RUNNING").exists():
        return outcome("unclean", f"RUNNING left after exit {rc}", exit=rc, input=desc)
    if rc == 2:
        return outcome("refused", error_line(err)[:300], exit=rc, input=desc)
    for js in sorted(out.glob("*.json")) if out.is_dir() else []:
        try:
            strict_json(js)
        except (OSError, ValueError) as exc:
            return outcome("unclean", f"{js.name}: {exc}", exit=rc, input=desc)
    if rc == 1:
        return outcome("incomplete", error_line(err)[:300], exit=rc, input=desc)
    return outcome("complete", desc, exit=rc)


FAMILIES = {"commands": (gen_commands, run_commands, 240)}
