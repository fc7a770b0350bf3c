"""The in-process families: fuzzed configs, hostile MuJoCo plant options,
physically hostile runs, hostile sweep files, API misuse.

Each family is ``gen(rng, n) -> [spec]`` (deterministic from the seed; a
spec is JSON) and ``run(spec, case_dir, ctx) -> outcome``. The driver runs
them in a child process under a watchdog (hostile.py), so a hang or a crash
of one case is recorded and the family goes on.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tomllib
from pathlib import Path

import numpy as np

from common import (EXAMPLES, check_sim_dir, classify_exit, error_line, lost_user_files,
                    outcome, prepare_out, run_cli, strict_json, toml_dumps, toml_value)

NAN, INF = float("nan"), float("inf")

#: values no config key should take quietly
HOSTILE = [NAN, INF, -INF, 1e308, -1e308, 1e-308, 5e-324, -5e-324, 0, 0.0, -0.0, -1, 1, -1.5,
           10 ** 400, -(10 ** 30), 2 ** 63, 1e20, 1e-20, "x", "", "1.5", "nan",
           "\x00\x07\x1b[31m", "\u00e9\u202e\ufeff", "a" * 5000, [], [NAN], [1, 2], [1, 2, 3, 4],
           [[1, 2, 3]] * 3, [0.0, 0.0, 0.0], {"x": 1}, {}, True, False, [True, 1, "a"],
           [1e308] * 3, list(range(200)), [[[[1]]]], [INF, 0, 0], [-1, -1, -1]]

TABLES = ("robot", "trajectory", "controller", "plant", "simulation", "sensor")


def _examples():
    out = {}
    for p in sorted(EXAMPLES.glob("*.toml")):
        with open(p, "rb") as fh:
            out[p.name] = tomllib.load(fh)
    return out


def _printer_experiment():
    with open(EXAMPLES / "printer_delta.toml", "rb") as fh:
        robot = tomllib.load(fh)["robot"]
    return {"description": "printer robot holding a point", "robot": robot,
            "trajectory": {"type": "hold", "point": [0.0, 0.0, 0.35]},
            "controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
            "plant": {"type": "rigid-rod"},
            "simulation": {"duration": 0.2, "start": [0.0, 0.0, 0.35]}}


def _known_keys():
    """Every key of the resolved paper experiment on each plant (table -> keys)."""
    from lindelta.config import paper_experiment

    keys = {}
    for plant in ("mujoco", "rigid-rod"):
        for c in ("ctc", "pid"):
            res = paper_experiment(c, plant=plant).resolved
            for t, tab in res.items():
                if isinstance(tab, dict):
                    keys.setdefault(t, set()).update(tab)
    return {t: sorted(k) for t, k in keys.items()}


def _near_values(rng, x):
    if isinstance(x, bool):
        return [not x, int(x), str(x).lower()]
    if isinstance(x, (int, float)):
        return [x * 1e6, -x, x * 1e-9, str(x), [x], [x] * 3, x + 0.5, x * (1 + 1e-15),
                float(x) * 1e300, [[x]]]
    if isinstance(x, str):
        return [x.upper(), x + " ", x[:-1], x + "\x00", " " + x, x * 100, [x], 1]
    if isinstance(x, list):
        return [x[:-1], x + x, [str(e) for e in x], [x], [[e] for e in x], x[::-1] + [NAN]]
    return [None]


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        yield prefix + (k,), v


def _get_parent(d, path):
    cur = d
    for k in path[:-1]:
        nxt = cur.get(k)
        if not isinstance(nxt, dict):
            nxt = {}
            cur[k] = nxt
        cur = nxt
    return cur


def _typo(rng, key):
    if len(key) < 2:
        return key + "x"
    i = rng.randrange(len(key) - 1)
    kind = rng.randrange(3)
    if kind == 0:
        return key[:i] + key[i + 1] + key[i] + key[i + 2:]
    if kind == 1:
        return key[:i] + key[i + 1:]
    return key + rng.choice(["s", "_", "1", "\u00e9"])


def _hostile(rng, cur=None):
    pool = HOSTILE + (_near_values(rng, cur) if cur is not None else [])
    v = rng.choice(pool)
    return copy.deepcopy(v)


def _mutate(rng, d, known):
    """One structural mutation of config dict ``d`` (in place); returns its
    description and whether it touched the run length."""
    leaves = list(_leaves(d))
    op = rng.choice(["set", "set", "set", "set-known", "set-known", "unknown", "del", "type",
                     "table", "nest", "newtable"])
    if op == "set" and leaves:
        path, cur = rng.choice(leaves)
        val = _hostile(rng, cur if not isinstance(cur, dict) else None)
        _get_parent(d, path)[path[-1]] = val
        return f"set {'.'.join(map(str, path))} = {toml_value(val)[:60]}", path
    if op == "set-known":
        t = rng.choice(sorted(known))
        k = rng.choice(known[t])
        if not isinstance(d.get(t), dict):
            d[t] = {}
        cur = d[t].get(k)
        val = _hostile(rng, cur)
        d[t][k] = val
        return f"set {t}.{k} = {toml_value(val)[:60]}", (t, k)
    if op == "unknown":
        t = rng.choice(list(TABLES) + [None])
        keys = known.get(t, ["x"]) if t else ["description"]
        k = rng.choice([_typo(rng, rng.choice(keys)), "zzz", "", "a.b", "\x01", "type "])
        target = d if t is None else d.setdefault(t, {}) if isinstance(d.get(t, {}), dict) else d
        target[k] = rng.choice([1, "x", 1.5, [1]])
        return f"unknown key {t}.{k!r}", None
    if op == "del" and leaves:
        path, _ = rng.choice(leaves)
        _get_parent(d, path).pop(path[-1], None)
        return f"delete {'.'.join(map(str, path))}", path
    if op == "type":
        t = rng.choice(["trajectory", "controller", "plant"])
        val = rng.choice(["helix", "hold", "point_to_point", "waypoints", "recorded", "pick_place",
                          "fourier", "ctc", "pid", "pd-gravity", "pd-feedforward", "task-ctc",
                          "sliding-mode", "adrc", "eso-pd", "adaptive", "mujoco", "rigid-rod",
                          "MUJOCO", "nope", "", 3, None])
        if not isinstance(d.get(t), dict):
            d[t] = {}
        if val is None:
            d[t].pop("type", None)
        else:
            d[t]["type"] = val
        return f"{t}.type = {val!r}", None
    if op == "table":
        t = rng.choice(TABLES)
        val = rng.choice([3, "robot", [1, 2], [], True, [{"a": 1}]])
        d[t] = val
        return f"table {t} = {val!r}", None
    if op == "nest" and leaves:
        path, cur = rng.choice(leaves)
        if not isinstance(cur, dict):
            _get_parent(d, path)[path[-1]] = {str(path[-1]): cur}
            return f"nest {'.'.join(map(str, path))}", path
    t = rng.choice(list(TABLES) + ["actuators", "cycle", "base", "sweep", "Robot", "robot "])
    d[t] = {rng.choice(["a", "kp", "type", "m_p", "x"]): _hostile(rng)}
    return f"new table {t}", None


def _scale(rng, d):
    """A mild mutation: one numeric leaf scaled (often still a valid run)."""
    leaves = [(p, v) for p, v in _leaves(d) if isinstance(v, (int, float))
              and not isinstance(v, bool) and p[-1] not in ("seed", "delay", "cycles")]
    if not leaves:
        return "no numeric leaf", None
    path, cur = rng.choice(leaves)
    f = rng.choice([0.5, 0.9, 0.99, 1.01, 1.1, 2.0, 10.0, 0.1, 1e-3, 1e3, -1.0])
    _get_parent(d, path)[path[-1]] = cur * f
    return f"scale {'.'.join(map(str, path))} by {f:g}", path


def _random_dict(rng, depth=0):
    d = {}
    for _ in range(rng.randint(0, 5)):
        k = rng.choice(list(TABLES) + ["type", "kp", "a", "z_min", "duration", "x", "",
                                       "description"])
        if depth < 3 and rng.random() < 0.4:
            d[k] = _random_dict(rng, depth + 1)
        else:
            d[k] = _hostile(rng)
    return d


_RUN_LENGTH = {("simulation", "duration"), ("simulation", "control_rate"),
               ("plant", "physics_dt")}


def _ticks_ok(d) -> bool:
    """Whether the run of ``d`` is short (or will be refused anyway)."""
    sim = d.get("simulation") if isinstance(d.get("simulation"), dict) else {}
    dur, rate = sim.get("duration", 10.0), sim.get("control_rate", 1000.0)
    plant = d.get("plant") if isinstance(d.get("plant"), dict) else {}
    dt = plant.get("physics_dt", 1e-3)
    try:
        dur, rate, dt = float(dur), float(rate), float(dt)
    except (TypeError, ValueError, OverflowError):
        return True
    if not all(math.isfinite(x) and x > 0 for x in (dur, rate, dt)):
        return True
    ticks = dur * rate
    steps = dur / dt
    return ticks <= 4000 and steps <= 4e4 or ticks > 1e7


def gen_fuzz(rng, n):
    ex = _examples()
    known = _known_keys()
    sim_bases = {k: v for k, v in ex.items()
                 if k in ("paper_ctc.toml", "paper_pid.toml", "payload_unknown.toml",
                          "faults.toml")}
    sim_bases["printer"] = _printer_experiment()
    specs = []
    for i in range(n):
        r = rng.random()
        spec = {"i": i, "set": [], "force": rng.random() < 0.9}
        if r < 0.07:  # another kind of example file, mutated or not
            name = rng.choice(sorted(k for k in ex if k not in sim_bases))
            d = copy.deepcopy(ex[name])
            spec["base"] = name
            desc = ["as is"] if rng.random() < 0.3 else [_mutate(rng, d, known)[0]]
        elif r < 0.15:
            d = _random_dict(rng)
            spec["base"] = "random"
            desc = ["random dict"]
        else:
            name = rng.choice(sorted(sim_bases))
            d = copy.deepcopy(sim_bases[name])
            spec["base"] = name
            desc = []
            touched = False
            mild = rng.random() < 0.35
            for _ in range(rng.choice([1, 1, 1, 2, 2, 3, 4])):
                text, path = _scale(rng, d) if mild else _mutate(rng, d, known)
                desc.append(text)
                touched |= bool(path) and tuple(path[:2]) in _RUN_LENGTH
            if not touched:
                sim = d.get("simulation")
                if isinstance(sim, dict) or sim is None:
                    d.setdefault("simulation", {})
                    if isinstance(d["simulation"], dict):
                        d["simulation"]["duration"] = rng.choice([0.05, 0.1, 0.2])
            if rng.random() < 0.4 and isinstance(d.get("plant"), dict):
                d["plant"].setdefault("type", "rigid-rod")
            if not _ticks_ok(d) and isinstance(d.get("simulation"), dict):
                d["simulation"]["duration"] = 0.1
                if not _ticks_ok(d):
                    d["simulation"]["duration"] = "long run replaced"
                desc.append("run too long for the campaign: duration replaced")
        text = toml_dumps(d)
        # text-level mutations and special files
        t = rng.random()
        kind = "toml"
        if t < 0.04:
            text = "\ufeff" + text
            desc.append("UTF-8 BOM")
        elif t < 0.08:
            pos = rng.randrange(len(text) + 1)
            text = text[:pos] + rng.choice(["\x00", "\x07", "\x1b", "\x7f", "\u2028"]) + text[pos:]
            desc.append(f"control character at {pos}")
        elif t < 0.11:
            pos = rng.randrange(len(text) + 1)
            text = text[:pos]
            desc.append(f"truncated at {pos}")
        elif t < 0.13:
            text = text.replace("\n", "\r\n")
            desc.append("CRLF")
        elif t < 0.15:
            lines = text.splitlines(True)
            if lines:
                j = rng.randrange(len(lines))
                lines.insert(j, lines[j])
            text = "".join(lines)
            desc.append("a line twice")
        elif t < 0.17:
            kind = "bytes-latin1"
            desc.append("not UTF-8 (latin-1 bytes)")
        elif t < 0.30:
            kind = rng.choice(["empty", "blank", "huge-comment", "huge-valid", "binary",
                               "deep-array", "deep-tables", "deep-inline", "long-string",
                               "directory", "missing", "dev-zero", "dev-null", "symlink-loop",
                               "many-keys", "deep-arrays-of-tables"])
            desc = [kind]
            text = ""
        spec.update(desc=desc, kind=kind, text=text)
        if rng.random() < 0.12:
            spec["set"] = [rng.choice(
                ["controller.kp=nan", "=", "a.b.c.d=1", "robot=1", "simulation.duration=1e400",
                 "plant.type=\"nope\"", "controller.kp=[1,2", " =3", "robot.m_p=-0.1",
                 "simulation.duration=0.1", "plant.type=rigid-rod", "sensor.delay=1e9",
                 "controller.kp=\"\x07\"", "robot.gravity=[0,0]", "description=\"\ufeff\"",
                 "simulation.start=\"nowhere\"", "robot.z_min=0.9", "trajectory.r0=1e6"])]
        specs.append(spec)
    return specs


def _write_config(spec, path: Path) -> str:
    kind, text = spec["kind"], spec["text"]
    if kind == "toml":
        path.write_text(text, encoding="utf-8", newline="")
    elif kind == "bytes-latin1":
        path.write_bytes(text.encode("utf-8") + "\n# caf\u00e9\n".encode("latin-1"))
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "blank":
        path.write_text("\n  \n\t\n")
    elif kind == "huge-comment":
        path.write_text("# " + "x" * 1_200_000 + "\n[controller]\ntype = \"ctc\"\n")
    elif kind == "huge-valid":
        path.write_text("[controller]\ntype = \"ctc\"\nkp = 1500.0\nkv = 200.0\n" +
                        "".join(f"# {i:08d} padding\n" for i in range(80_000)))
    elif kind == "binary":
        path.write_bytes(bytes((i * 7919 + 13) % 256 for i in range(8192)))
    elif kind == "deep-array":
        path.write_text("a = " + "[" * 600 + "]" * 600 + "\n")
    elif kind == "deep-tables":
        path.write_text("[[" + ".".join(["a"] * 600) + "]]\n")
    elif kind == "deep-inline":
        path.write_text("a = " + "{b = " * 300 + "1" + "}" * 300 + "\n")
    elif kind == "deep-arrays-of-tables":
        path.write_text("".join("[[" + ".".join(["t"] * k) + "]]\n" for k in range(1, 200)))
    elif kind == "long-string":
        path.write_text("description = \"" + "y" * 900_000 + "\"\n[controller]\ntype = \"ctc\"\n"
                        "kp = 1500.0\nkv = 200.0\n[plant]\ntype = \"rigid-rod\"\n"
                        "[simulation]\nduration = 0.05\n")
    elif kind == "many-keys":
        path.write_text("[robot]\n" + "".join(f"k{i} = {i}\n" for i in range(20000)))
    elif kind == "directory":
        path.mkdir()
    elif kind == "missing":
        return str(path.parent / "does-not-exist.toml")
    elif kind == "dev-zero":
        return "/dev/zero"
    elif kind == "dev-null":
        return "/dev/null"
    elif kind == "symlink-loop":
        path.symlink_to(path)
    return str(path)


def _sim_case(argv, out: Path, sums, force_used: bool):
    rc, so, err, tb, warns = run_cli(argv)
    bad = classify_exit(rc, err, tb, warns)
    lost = lost_user_files(out, sums) if sums else []
    if lost:
        return outcome("files-lost", "; ".join(lost), exit=rc, error=error_line(err))
    if bad is not None:
        bad["exit"] = rc
        return bad
    if rc == 2:
        if out.exists() and (out / "RUNNING").exists():
            return outcome("unclean", "refused after claiming the directory (RUNNING left)",
                           exit=rc, error=error_line(err))
        return outcome("refused", error_line(err)[:300], exit=rc)
    probs = check_sim_dir(out, rc)
    if probs:
        cls = probs[0][0]
        return outcome(cls, "; ".join(p[1] for p in probs), exit=rc, error=error_line(err))
    if rc == 0:
        return outcome("complete", "", exit=rc)
    return outcome("incomplete", error_line(err)[:300], exit=rc)


def run_fuzz(spec, case_dir: Path, ctx):
    import random

    rng = random.Random(f"fuzz-files-{spec['i']}")
    cfg = _write_config(spec, case_dir / "cfg.toml")
    out = case_dir / "out"
    sums = prepare_out(out, rng, ctx.get("reference")) if spec["force"] else {}
    argv = ["simulate", cfg, "--out", str(out)] + (["--force"] if spec["force"] else [])
    for s in spec["set"]:
        argv += ["--set", s]
    return _sim_case(argv, out, sums, spec["force"])


# --------------------------------------------------------------------------- #
# hostile MuJoCo plant options
PLANT_VALUES = {
    "solref": [[1e-6, 1.0], [0.002, 1e-9], [1e3, 1.0], [0.002], [0.002, 1.0, 3.0], [-0.002, 1.0],
               [0.0, 0.0], [NAN, 1.0], "x", [["a"]], [1e300, 1e300], [5e-324, 1.0]],
    "solimp": [["a", "b"], [0.9, 0.95, 0.001, 0.5], [1.5, 0.95, 0.001, 0.5, 2],
               [0.0, 0.0, 0.0, 0.0, 0.0], [0.9999, 0.9999, 0.001, 0.5, 1e300],
               [0.9999, 0.9999, 1e300, 0.5, 2.0], [0.9999, 0.9999, 5e-324, 0.5, 2.0],
               [0.5, 0.1, 0.001, 0.5, 2.0], [1.0, 1.0, 0.001, 0.5, 2.0],
               [0.9, 0.9, 0.001, 0.5, 0.5], [NAN] * 5],
    "xy_radius": [0, 1e-9, 0.012, 0.5, 10.0, "x", -0.1, 1e300, 5e-324],
    "ctrlrange": [1e-300, 1e-3, 0.5, 10.0, 1e10, 1e11, "x", 10 ** 400, [10.0, 10.0], -10.0],
    "slider_margin": [0.0, 1e-9, 10.0, [1], -0.01, 1e300, NAN],
    "hinge_margin_deg": [0.0, 90.0, 1e9, -3.0, 1e-12, 179.0],
    "platform_thickness": [1e300, 5e-324, 1e-5, 1.0, 1.0001, 9e-6, 0.0, "thin"],
    "physics_dt": [1e-4, 5e-4, 1e-3, 2e-3, 3e-4, 1e-9, 5e-324, 0.1, -1e-3, 1.0, 1e-5],
    "integrator": ["RK4", "Euler", "implicit", "implicitfast", "rk4", "", "RK5", 3, ["RK4"]],
    "residual_limit": [1e-15, 1e-12, 1e3, 1e300, 0.0],
    "tilt_limit": [1e-15, 1e-9, 3.2, 1e300, 0.0],
    "rod_radius": [0.0, 1e-9, 0.05, 0.2, 1.0, -0.005, 1e300],
    "viscous": [0.0, 1e3, 1e5, [1.0, 2.0, 3.0], [1.0, 2.0], -1.0, 1e300],
    "coulomb": [0.0, 1.0, 1e3, 1e5, [0.3, 0.3, 0.5], -1.0],
    "coulomb_velocity": [1e-3, 1e-9, 1.0],
    "type": ["mujoco", "MuJoCo", "mujoco ", "rigid-rod"],
    "stiffness": [1.0],
    "timestep": [1e-3],
}


def gen_plant(rng, n):
    specs = []
    keys = sorted(PLANT_VALUES)
    for i in range(n):
        sets = []
        for _ in range(rng.choice([1, 1, 2, 2, 3])):
            k = rng.choice(keys)
            pool = PLANT_VALUES[k] + ([rng.choice(HOSTILE)] if rng.random() < 0.25 else [])
            v = copy.deepcopy(rng.choice(pool))
            sets.append(f"plant.{k}={toml_value(v)}")
        if rng.random() < 0.06:
            sets.append(rng.choice(["plant.solref=[1,", "plant.solimp=0.9 0.9", "plant.=1",
                                    "plant.solref.x=1", "plant=3"]))
        rate = rng.choice([1000.0, 1000.0, 1000.0, 500.0, 250.0])
        specs.append({"i": i, "base": rng.choice(["paper", "paper", "printer"]), "set": sets,
                      "rate": rate, "duration": rng.choice([0.1, 0.2]), "force": True})
    return specs


def _plant_base(name, case_dir: Path, duration, rate) -> str:
    if name == "printer":
        d = _printer_experiment()
        d["plant"] = {"type": "mujoco"}
    else:
        with open(EXAMPLES / "paper_ctc.toml", "rb") as fh:
            d = tomllib.load(fh)
        d.setdefault("plant", {})["type"] = "mujoco"
    d.setdefault("simulation", {}).update(duration=duration, control_rate=rate)
    p = case_dir / "base.toml"
    p.write_text(toml_dumps(d))
    return str(p)


def run_plant(spec, case_dir: Path, ctx):
    import random

    rng = random.Random(f"plant-files-{spec['i']}")
    cfg = _plant_base(spec["base"], case_dir, spec["duration"], spec["rate"])
    out = case_dir / "out"
    sums = prepare_out(out, rng, ctx.get("reference"))
    argv = ["simulate", cfg, "--out", str(out), "--force"]
    for s in spec["set"]:
        argv += ["--set", s]
    # a physics step the campaign cannot afford: refused by lindelta or by us
    return _sim_case(argv, out, sums, True)


# --------------------------------------------------------------------------- #
# physically hostile but valid runs
PHYS = [
    {"simulation.control_rate": 1.0, "simulation.duration": 3.0},
    {"simulation.control_rate": 2.0, "simulation.duration": 2.0},
    {"simulation.control_rate": 5.0},
    {"simulation.control_rate": 20.0},
    {"simulation.control_rate": 50.0},
    {"simulation.force_limit": 1e-300},
    {"simulation.force_limit": 1e-6},
    {"simulation.force_limit": 0.5},
    {"simulation.force_limit": 3.0},
    {"simulation.force_limit": [50.0, 50.0, 1.0]},
    {"controller.force_limit": 1.0},
    {"plant.viscous": 100.0},
    {"plant.viscous": 300.0},
    {"plant.coulomb": 5.0},
    {"plant.coulomb": 20.0},
    {"plant.coulomb": [0.0, 0.0, 30.0]},
    {"robot.m_p": 1e-6},
    {"robot.m_p": 20.0},
    {"robot.m_p": 200.0},
    {"robot.m_s": 1e-4},
    {"robot.m_s": 50.0},
    {"robot.m_l": 1e-6},
    {"robot.m_l": 5.0},
    {"robot.m_load": 5.0},
    {"robot.m_load": 50.0},
    {"robot.m_load": 2.0, "controller.model_robot.m_load": 0.0},
    {"controller.model_robot.m_p": 5.0},
    {"sensor.position_noise": 1e-3},
    {"sensor.position_noise": 1e-2},
    {"sensor.velocity_noise": 1.0},
    {"sensor.quantization": 1e-3},
    {"sensor.delay": 5},
    {"sensor.delay": 30},
    {"sensor.dropout": 0.5},
    {"sensor.dropout": 0.99},
    {"controller.kp": 1e6, "controller.kv": 2e3},
    {"controller.kp": 4e6, "controller.kv": 4e3},
    {"controller.kp": 2.5e5, "controller.kv": 1.0},
    {"controller.kp": 1.0, "controller.kv": 0.1},
    {"controller.kp": 1500.0, "controller.kv": 1e-3},
    {"controller.kp": 1500.0, "controller.kv": 1800.0},
    {"robot.gravity": [0.0, 0.0, -100.0]},
    {"robot.gravity": [50.0, 0.0, 0.0]},
    {"trajectory.a": 40.0, "trajectory.b": 40.0},
    {"trajectory.r0": 0.1},
    {"simulation.start": "reference", "simulation.max_tracking_error": 1e-4},
    {"simulation.max_tracking_error": 1e-3},
    {"simulation.start": [0.1, 0.1, 0.7]},
    {"sensor.delay": 10, "sensor.position_noise": 1e-4, "controller.kp": 4e4,
     "controller.kv": 400.0},
    {"simulation.force_limit": 10.0, "robot.m_load": 3.0},
    {"plant.viscous": 50.0, "plant.coulomb": 5.0, "sensor.dropout": 0.3},
    {"controller.type": "pid", "controller.kp": 1e6, "controller.ki": 1e5, "controller.kd": 1e4},
    {"controller.type": "pid", "controller.kp": 10.0, "controller.ki": 0.0, "controller.kd": 0.0},
    {"controller.type": "pid", "controller.kp": 2500.0, "controller.ki": 1e5,
     "controller.kd": 350.0},
]


def gen_physical(rng, n):
    specs = []
    for i in range(n):
        sc = PHYS[(i // 2) % len(PHYS)]
        if i >= 2 * len(PHYS):  # beyond the list: pairs of scenarios
            a, b = rng.sample(PHYS, 2)
            sc = {**a, **b}
        plant = ("rigid-rod", "mujoco")[i % 2]
        robot = "printer" if (i // (2 * len(PHYS))) % 2 == 1 or rng.random() < 0.2 else "paper"
        specs.append({"i": i, "plant": plant, "robot": robot, "set": sc,
                      "duration": sc.get("simulation.duration", 1.5)})
    return specs


def _pid_gains(d, sc):
    if sc.get("controller.type") == "pid":
        d["controller"] = {"type": "pid"}


def run_physical(spec, case_dir: Path, ctx):
    import random

    rng = random.Random(f"phys-files-{spec['i']}")
    if spec["robot"] == "printer":
        d = _printer_experiment()
        d["trajectory"] = {"type": "helix", "r0": 0.02, "z0": 0.3, "v": 0.02}
        d["simulation"] = {"start": "paper"}
    else:
        with open(EXAMPLES / "paper_ctc.toml", "rb") as fh:
            d = tomllib.load(fh)
    sc = dict(spec["set"])
    if sc.get("controller.type") == "pid":
        d["controller"] = {"type": "pid", "kp": 2500.0, "ki": 200.0, "kd": 350.0}
    if spec["robot"] == "printer" and "trajectory.a" in sc:
        sc["trajectory.r0"] = 0.01
    d["plant"] = {"type": spec["plant"]}
    d.setdefault("simulation", {})["duration"] = spec["duration"]
    cfg = case_dir / "cfg.toml"
    cfg.write_text(toml_dumps(d))
    out = case_dir / "out"
    sums = prepare_out(out, rng, ctx.get("reference"))
    argv = ["simulate", str(cfg), "--out", str(out), "--force"]
    for k, v in sc.items():
        if k != "controller.type":
            argv += ["--set", f"{k}={toml_value(v)}"]
    return _sim_case(argv, out, sums, True)


# --------------------------------------------------------------------------- #
# hostile sweep files
_BASE = {"plant": {"type": "rigid-rod"}, "controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
         "simulation": {"duration": 0.1}}


def _sweep_text(rng, i):
    """(description, sweep file text, needs) of hostile sweep file ``i``."""
    base = copy.deepcopy(_BASE)
    sweep = {"mode": "grid"}
    grid = {"controller.kp": [1000.0, 1500.0]}
    top = {}
    kind = i % 40
    desc = ""
    if kind == 0:
        grid = {"controller.kp": [NAN, 1.0]}
        desc = "NaN in a grid"
    elif kind == 1:
        grid = {"controller.kp": {"low": -1e308, "high": 1e308, "num": 2}}
        desc = "grid -1e308..1e308"
    elif kind == 2:
        grid = {"controller.kp": {"low": 1.0, "high": 1.0, "num": 2}}
        desc = "low == high"
    elif kind == 3:
        grid = {"controller.kp": {"low": 1.0, "high": 2.0, "num": rng.choice([1, 0, -1, 2.5, "x",
                                                                             10 ** 9])}}
        desc = "bad num"
    elif kind == 4:
        grid = {"controller.kp": {"low": 1.0, "high": 2.0, "num": 2, "scale": "cubic"}}
        desc = "bad scale"
    elif kind == 5:
        grid = {"controller.kp": []}
        desc = "empty list"
    elif kind == 6:
        grid = {"controller.kp": [1500.0, 1500.0]}
        desc = "duplicate values"
    elif kind == 7:
        sweep["mode"] = rng.choice(["both", "", 3, "GRID"])
        desc = "bad mode"
    elif kind == 8:
        sweep = {"mode": "random", "samples": rng.choice([0, -1, 10 ** 12, "x", NAN, 1.5])}
        grid = None
        top["sweep.random"] = {"controller.kp": {"low": 1000.0, "high": 2000.0}}
        sweep["seed"] = 1
        desc = "bad samples"
    elif kind == 9:
        sweep = {"mode": "random", "samples": 1, "seed": rng.choice([None, -1, 1e30, "x", 2 ** 70])}
        if sweep["seed"] is None:
            del sweep["seed"]
        grid = None
        top["sweep.random"] = {"controller.kp": {"low": 1000.0, "high": 2000.0}}
        desc = "bad seed"
    elif kind == 10:
        grid = {"controller.kpp": [1.0, 2.0]}
        desc = "unknown key"
    elif kind == 11:
        grid = {rng.choice(["robot", "a.b.c.d.e", "controller.\x07", "", ".kp",
                            "controller.model_robot.zz"]): [1.0, 2.0]}
        desc = "bad key"
    elif kind == 12:
        top["base"] = rng.choice(["missing.toml", ".", "/dev/zero", "/dev/null", "SELF",
                                  "../examples/sweep_gains.toml", 3, ""])
        base = None
        desc = f"bad base {top['base']!r}"
    elif kind == 13:
        base["plant"]["type"] = "mujoco"
        grid = {"plant.ctrlrange": ["x", 1.0]}
        desc = "plant ctrlrange 'x' in a grid"
    elif kind == 14:
        base["plant"]["type"] = "mujoco"
        grid = {"plant.platform_thickness": [1e300, 0.01]}
        desc = "platform_thickness 1e300 in a grid"
    elif kind == 15:
        base["plant"]["type"] = "mujoco"
        grid = {"robot.m_l": [0.0, 0.08]}
        desc = "m_l = 0 in a grid (mujoco)"
    elif kind == 16:
        grid = {"controller.kp": [1500.0, "x"]}
        desc = "mixed types"
    elif kind == 17:
        sweep["batch_size"] = rng.choice([0, -1, 10 ** 9, "x", 1.5])
        desc = "bad batch_size"
    elif kind == 18:
        top["name"] = "n\x00\x1b[2J" + "z" * 3000
        desc = "name with control characters"
    elif kind == 19:
        top["description"] = "d" * 900_000
        desc = "0.9 MB description"
    elif kind == 20:
        top["base_file"] = "paper_ctc.toml"
        top["base"] = "../examples/paper_ctc.toml"
        base = None
        desc = "unknown top-level key with a base file"
    elif kind == 21:
        top["sweep.random"] = {"controller.kp": {"low": 1.0, "high": 2.0}}
        desc = "grid mode with a random table"
    elif kind == 22:
        grid = {"controller": {"kp": [1000.0, 1500.0]}, "controller.kp": [3.0, 4.0]}
        desc = "the same key nested and dotted"
    elif kind == 23:
        top["sweep.set"] = {"plant.solref": "x"}
        base["plant"]["type"] = "mujoco"
        desc = "hostile [sweep.set]"
    elif kind == 24:
        top["sweep.set"] = {"simulation.duration": 1e400}
        desc = "duration 1e400 in [sweep.set]"
    elif kind == 25:
        grid = {"controller.kp": [-1.0, 1500.0]}
        desc = "one run not positive definite"
    elif kind == 26:
        grid = {"simulation.force_limit": [1e-300, 10.0]}
        desc = "valid: a run that loses the robot"
    elif kind == 27:
        grid = {"plant.coulomb": [1e5, 0.0]}
        desc = "coulomb 1e5 in a grid"
    elif kind == 28:
        grid = {"controller.kp": {"low": 1e-300, "high": 1e300, "num": 2, "scale": "log"}}
        desc = "log grid over 600 decades"
    elif kind == 29:
        grid = {"controller.kp": {"low": 0.0, "high": 1.0, "num": 2, "scale": "log"}}
        desc = "log grid from 0"
    elif kind == 30:
        grid = {"controller.kp": {"values": [1.0, 2.0]}}
        desc = "values table in grid mode"
    elif kind == 31:
        sweep = {"mode": "random", "samples": 2, "seed": 3}
        top["sweep.random"] = {"controller.kp": {"low": 2000.0, "high": 1000.0}}
        grid = None
        desc = "random low > high"
    elif kind == 32:
        sweep = {"mode": "random", "samples": 2, "seed": 3}
        top["sweep.random"] = {"controller.kp": {"values": []}}
        grid = None
        desc = "random empty values"
    elif kind == 33:
        base = {"controller": "ctc"}
        desc = "base table not a table"
    elif kind == 34:
        grid = {"controller.kp": [1000.0, 1500.0]}
        top["text"] = "BOM"
        desc = "UTF-8 BOM"
    elif kind == 35:
        top["text"] = "deep"
        desc = "deeply nested"
    elif kind == 36:
        top["text"] = "huge"
        desc = "1.5 MB file"
    elif kind == 37:
        grid = {"plant.type": ["mujoco", "rigid-rod"]}
        desc = "valid: plant type in the grid"
    elif kind == 38:
        grid = {"sensor.delay": [0, 1e9]}
        desc = "delay 1e9 in a grid"
    elif kind == 39:
        grid = {"robot.z_min": [0.3411, 0.9]}
        desc = "z_min above z_max in a grid"
    d = dict(top)
    text_kind = d.pop("text", None)
    for k in [k for k in d if k.startswith("sweep.")]:
        d.pop(k)
    if base is not None:
        d["base"] = base
    s = dict(sweep)
    if grid is not None:
        s["grid"] = grid
    for k, v in top.items():
        if k.startswith("sweep."):
            s[k.split(".", 1)[1]] = v
    d["sweep"] = s
    text = toml_dumps(d)
    if text_kind == "BOM":
        text = "\ufeff" + text
    elif text_kind == "deep":
        text += "x = " + "[" * 500 + "]" * 500 + "\n"
    elif text_kind == "huge":
        text += "".join(f"# pad {j:09d}\n" for j in range(100_000))
    return desc, text


def gen_sweep(rng, n):
    specs = []
    for i in range(n):
        desc, text = _sweep_text(rng, i)
        specs.append({"i": i, "desc": desc, "text": text,
                      "workers": 1 if i % 5 == 4 else 0, "force": rng.random() < 0.5})
    return specs


def run_sweep_file(spec, case_dir: Path, ctx):
    import random

    rng = random.Random(f"sweep-files-{spec['i']}")
    p = case_dir / "sweep.toml"
    text = spec["text"].replace('"SELF"', json.dumps(str(p)))
    p.write_text(text, encoding="utf-8")
    out = case_dir / "out"
    sums = plant_files_for_sweep(out, rng) if spec["force"] else {}
    argv = ["sweep", str(p), "--out", str(out), "--workers", str(spec["workers"])]
    if spec["force"]:
        argv.append("--force")
    rc, so, err, tb, warns = run_cli(argv)
    bad = classify_exit(rc, err, tb, warns)
    lost = lost_user_files(out, sums) if sums else []
    if lost:
        return outcome("files-lost", "; ".join(lost), exit=rc)
    if bad is not None:
        bad["exit"] = rc
        return bad
    if rc == 2:
        if out.exists() and (out / "RUNNING").exists():
            return outcome("unclean", "refused after claiming (RUNNING left)", exit=rc,
                           error=error_line(err))
        return outcome("refused", error_line(err)[:300], exit=rc)
    if rc == 1:
        return outcome("incomplete", error_line(err)[:300], exit=rc)
    probs = check_sweep_dir(out, ctx)
    if probs:
        return outcome(probs[0][0], "; ".join(p[1] for p in probs), exit=rc)
    lines = [json.loads(x) for x in (out / "runs.jsonl").read_text().splitlines() if x]
    n_ok = sum(1 for r in lines if r["complete"])
    return outcome("complete", f"{len(lines)} runs, {n_ok} complete", exit=rc)


def plant_files_for_sweep(out: Path, rng):
    from common import plant_user_files

    return plant_user_files(out, rng, with_journal=False)


def check_sweep_dir(out: Path, ctx) -> list:
    probs = []
    if (out / "RUNNING").exists():
        probs.append(("unclean", "RUNNING left after exit 0"))
    try:
        sj = strict_json(out / "sweep.json")
    except (OSError, ValueError) as exc:
        return [("unclean", f"sweep.json: {exc}")]
    lines = []
    for j, ln in enumerate((out / "runs.jsonl").read_text().splitlines()):
        try:
            lines.append(json.loads(ln, parse_constant=_nonstrict))
        except ValueError as exc:
            probs.append(("unclean", f"runs.jsonl line {j + 1}: {exc}"))
    ids = [r["id"] for r in lines]
    if len(ids) != len(set(ids)):
        probs.append(("wrong-outcome", "a run id appears twice in runs.jsonl"))
    n = sj.get("n_runs") or sj.get("runs") or None
    if isinstance(n, int) and n != len(ids):
        probs.append(("wrong-outcome", f"{len(ids)} lines for {n} runs"))
    for r in lines:
        m = r.get("metrics") or {}
        if r.get("complete"):
            vals = [m.get("max_abs_error_m"), m.get("rmse_norm_m"), m.get("max_abs_force_n")]
            if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in vals):
                probs.append(("false-complete", f"run {r['id']} complete with metrics {vals}"))
            if isinstance(m.get("max_abs_error_m"), (int, float)) and m["max_abs_error_m"] > 0.05 \
                    + 0.025 + 1e-9:
                probs.append(("false-complete", f"run {r['id']} complete with an error of "
                                                f"{m['max_abs_error_m']} m"))
    return probs


def _nonstrict(token):
    raise ValueError(f"non-standard JSON constant {token}")


# --------------------------------------------------------------------------- #
# API misuse: every call must raise a LindeltaError (a TypeError for a wrong
# number of arguments is Python's own and documented)
def _api_cases():
    import lindelta as ld
    from lindelta import kinematics as K

    R = ld.RobotParams.paper
    P = lambda: ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45,  # noqa: E731
                               m_p=0.1, m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81),
                               rod_radius=0.003, parallelogram_width=0.04)
    model = lambda: ld.MassSplitModel(R())  # noqa: E731
    ctc = lambda: ld.ComputedTorque(model(), 1500, 200)  # noqa: E731
    plant = lambda: ld.RigidRodPlant(R())  # noqa: E731
    helix = ld.Helix.paper
    sim = lambda **kw: ld.simulate(kw.pop("plant", plant()), kw.pop("ctrl", ctc()),  # noqa: E731
                                   kw.pop("traj", helix()), kw.pop("duration", 0.01), **kw)
    c = []
    add = lambda name, fn, arity=False: c.append((name, fn, arity))  # noqa: E731
    for k, v in [("a", "x"), ("a", NAN), ("a", -1.0), ("L", 0.0), ("L", INF), ("c", [1, 2]),
                 ("z_min", 2.0), ("m_p", -1.0), ("m_s", NAN), ("m_l", "heavy"), ("m_load", -0.1),
                 ("gravity", (0, 0)), ("gravity", "down"), ("gravity", (NAN, 0, 0)),
                 ("tower_angles_deg", [1, 2]), ("tower_angles_deg", [0, 0, 0]),
                 ("rod_radius", -1.0), ("parallelogram_width", -0.04), ("q_min", NAN),
                 ("d", 1e300), ("a", 10 ** 400), ("a", None), ("a", True)]:
        add(f"RobotParams({k}={v!r})", lambda k=k, v=v: ld.RobotParams(**{k: v}))
    add("RobotParams(unknown=1)", lambda: ld.RobotParams(unknown=1), True)
    add("RobotParams.replace(L='x')", lambda: R().replace(L="x"))
    add("MassSplitModel(robot, w=2)", lambda: ld.MassSplitModel(R(), w=2.0))
    add("MassSplitModel(robot, w=nan)", lambda: ld.MassSplitModel(R(), w=NAN))
    add("MassSplitModel('robot')", lambda: ld.MassSplitModel("robot"))
    add("RigidRodModel(None)", lambda: ld.RigidRodModel(None))
    add("MassSplitModel.terms(q (2,))", lambda: model().terms([0.1, 0.1], [0, 0, 0]))
    add("RigidRodModel.terms(q nan)", lambda: ld.RigidRodModel(R()).terms([NAN] * 3, [0] * 3))
    add("RigidRodModel.terms('q', qd)", lambda: ld.RigidRodModel(R()).terms("q", [0] * 3))
    for kw in [{"kp": -1, "kv": 200}, {"kp": [[1, 2], [3, 4]], "kv": 200}, {"kp": "x", "kv": 1},
               {"kp": 1500, "kv": NAN}, {"kp": [1, 2, 3, 4], "kv": 1}, {"kp": 1500, "kv": INF},
               {"kp": [[1, 0, 0], [0, 1, 0], [0, 0, -1]], "kv": 1},
               {"kp": 1500, "kv": 200, "force_limit": -1}, {"kp": 1500, "kv": 200,
                                                              "force_limit": [1, 2]}]:
        add(f"ComputedTorque(model, {kw})", lambda kw=kw: ld.ComputedTorque(model(), **kw))
    add("ComputedTorque('model', 1, 1)", lambda: ld.ComputedTorque("model", 1, 1))
    add("ComputedTorque(model) (no gains)", lambda: ld.ComputedTorque(model()), True)
    for kw in [{"kp": -1, "ki": 0, "kd": 0}, {"kp": 1, "ki": -1, "kd": 0},
               {"kp": "1", "ki": 0, "kd": 0}, {"kp": NAN, "ki": 0, "kd": 0},
               {"kp": 1, "ki": 0, "kd": [1, 2]}]:
        add(f"PID({kw})", lambda kw=kw: ld.PID(**kw))
    add("PID() (no gains)", lambda: ld.PID(), True)
    add("ComputedTorque call q (2,)", lambda: ctc()(0.0, [0.1, 0.1], [0, 0, 0],
                                                   ld.JointReference([0] * 3, [0] * 3, [0] * 3)))
    add("PID call ref=None", lambda: ld.PID(1, 0, 0)(0.0, [0.1] * 3, [0] * 3, None))
    for kw in [{"duration": -1}, {"duration": "x"}, {"duration": NAN}, {"duration": INF},
               {"duration": 0}, {"duration": 0.0105}, {"control_rate": 0},
               {"control_rate": -1000}, {"control_rate": "x"}, {"control_rate": NAN},
               {"control_rate": 3000.0}, {"start": "foo"}, {"start": [1, 2]},
               {"start": [NAN, 0, 0.5]}, {"start": [5.0, 5.0, 5.0]}, {"force_limit": -1},
               {"force_limit": [1, 2]}, {"force_limit": "x"}, {"force_limit": NAN},
               {"engine": "gpu"}, {"on_failure": "ignore"}, {"max_tracking_error": 0},
               {"max_tracking_error": -1}, {"max_tracking_error": "x"}, {"sensor": "x"},
               {"duration": 1e5}, {"plant": None}, {"ctrl": None}, {"traj": None},
               {"traj": "helix"}, {"plant": "rigid-rod"}, {"ctrl": lambda t: 0},
               {"engine": "compiled", "ctrl": lambda t, q, qd, ref: np.zeros(3)}]:
        shown = {k: (v if not callable(v) else "<callable>") for k, v in kw.items()}
        add(f"simulate({shown})", lambda kw=kw: sim(**dict(kw)))
    for kw in [{"position_noise": -1}, {"delay": -1}, {"delay": 1.5}, {"dropout": 1.0},
               {"dropout": NAN}, {"seed": -1}, {"quantization": "x"}]:
        add(f"SensorModel({kw})", lambda kw=kw: ld.SensorModel(**kw))
    for kw in [{"r0": -1}, {"a": NAN}, {"z0": "x"}, {"v": INF}]:
        add(f"Helix({kw})", lambda kw=kw: ld.Helix(**kw))
    add("Hold(point=[1, 2])", lambda: ld.Hold(point=[1, 2]))
    add("Hold(point='x')", lambda: ld.Hold(point="x"))
    add("Hold() (no point)", lambda: ld.Hold(), True)
    add("Helix.evaluate('t')", lambda: helix().evaluate("t"))
    add("Helix.evaluate([[nan]])", lambda: helix().evaluate([[NAN]]))
    for name in ["nope", "", None, 3]:
        add(f"make_plant({name!r}, robot)", lambda name=name: ld.plants.make_plant(name, R()))
    add("make_plant('mujoco', robot, solref='x')",
        lambda: ld.plants.make_plant("mujoco", R(), solref="x"))
    add("make_plant('mujoco', robot, stiffness=1)",
        lambda: ld.plants.make_plant("mujoco", R(), stiffness=1.0))
    add("make_plant('mujoco', 'robot')", lambda: ld.plants.make_plant("mujoco", "robot"))
    add("RigidRodPlant(robot, coulomb=-1)", lambda: ld.RigidRodPlant(R(), coulomb=-1.0))
    add("RigidRodPlant(robot, physics_dt=0)", lambda: ld.RigidRodPlant(R(), physics_dt=0.0))
    add("RigidRodPlant(robot, viscous=[1, 2])", lambda: ld.RigidRodPlant(R(), viscous=[1, 2]))
    add("plant.reset(q (2,))", lambda: plant().reset([0.1, 0.1], [0, 0, 0]))
    add("plant.reset(q nan)", lambda: plant().reset([NAN] * 3, [0, 0, 0]))
    add("plant.step(f (2,))", lambda: (lambda p: (p.reset(K.inverse(R(), [0, 0, 0.5]),
                                                         np.zeros(3)), p.step([1, 2], 1)))(plant()))
    add("plant.step(n=-1)", lambda: (lambda p: (p.reset(K.inverse(R(), [0, 0, 0.5]),
                                                       np.zeros(3)), p.step(np.zeros(3), -1)))(
        plant()))
    for p in [[1, 2], "x", [NAN, 0, 0.5], np.zeros((4, 2)), [5.0, 5.0, 5.0], [[[0, 0, 0.5]]]]:
        add(f"kinematics.inverse(robot, {np.asarray(p, dtype=object).tolist()!r})",
            lambda p=p: K.inverse(R(), p))
    for q in [[1, 2], "q", [NAN] * 3, [10.0, -10.0, 3.0], np.zeros((2, 2))]:
        add(f"kinematics.forward(robot, {np.asarray(q, dtype=object).tolist()!r})",
            lambda q=q: K.forward(R(), q))
    add("kinematics.jacobian(robot, (2,))", lambda: K.jacobian(R(), [0.0, 0.0]))
    add("kinematics.jacobian(robot, far away)", lambda: K.jacobian(R(), [3.0, 0.0, 0.5]))
    add("kinematics.check_points(t (3,), p (2, 3))",
        lambda: K.check_points(R(), [0, 1, 2], np.zeros((2, 3))))
    add("kinematics.inverse('robot', p)", lambda: K.inverse("robot", [0, 0, 0.5]))
    add("kinematics.in_workspace(robot, 'x')", lambda: K.in_workspace(R(), "x"))
    add("workspace.joint_ranges(robot, slider_margin=-1)",
        lambda: __import__("lindelta.workspace", fromlist=["x"]).joint_ranges(R(), -1.0))
    add("workspace.check_run(robot, 'result')",
        lambda: __import__("lindelta.workspace", fromlist=["x"]).check_run(R(), "result"))
    add("workspace.grid_points(robot, n=-5)",
        lambda: __import__("lindelta.workspace", fromlist=["x"]).grid_points(R(), -5))
    from lindelta import sizing as SZ
    add("sizing.Transmission(kind='gear')", lambda: SZ.Transmission(kind="gear"))
    add("sizing.Transmission(kind='belt', pulley_radius=-1)",
        lambda: SZ.Transmission(kind="belt", pulley_radius=-1.0))
    add("sizing.sizing('result')", lambda: SZ.sizing("result"))
    add("sizing.sizing(None, robot=robot)", lambda: SZ.sizing(None, robot=R()))
    from lindelta.identification import estimation as IE
    add("identification.read_log(missing)", lambda: IE.read_log("/nonexistent/log.csv"))
    add("identification.identify('log', robot)", lambda: IE.identify("log", R()))
    add("identification.prepare(log, cutoff=-1)", lambda: IE.prepare("log", cutoff=-1.0))
    from lindelta.identification import excitation as IX
    add("excitation.design(robot, harmonics=0)", lambda: IX.design(R(), harmonics=0))
    add("excitation.design('robot')", lambda: IX.design("robot"))
    from lindelta import calibration as CB
    from lindelta.calibration import data as CD, plan as CP
    add("calibration.fit(robot, 'sideways', q)", lambda: CB.fit(R(), "sideways", np.zeros((5, 3))))
    add("calibration.fit(robot, 'full', q (5, 2))",
        lambda: CB.fit(R(), "full", np.zeros((5, 2)), np.zeros((5, 3))))
    add("calibration.fit(robot, 'full', q, p wrong rows)",
        lambda: CB.fit(R(), "full", np.zeros((5, 3)), np.zeros((4, 3))))
    add("calibration.fit(robot, 'full', q nan)",
        lambda: CB.fit(R(), "full", np.full((20, 3), NAN), np.full((20, 3), NAN)))
    add("calibration.check_full(robot, q, p mm)",
        lambda: CD.check_full(R(), np.full((20, 3), 300.0), np.full((20, 3), 400.0)))
    add("calibration.check_probe(robot, 'xyz')", lambda: CD.check_probe(R(), "xyz"))
    add("calibration.plan(robot, 'full', 0)", lambda: CP.plan(R(), "full", 0))
    add("calibration.plan(robot, 'full', -3)", lambda: CP.plan(R(), "full", -3))
    add("calibration.plan(printer, 'weird', 10)", lambda: CP.plan(P(), "weird", 10))
    from lindelta.config import Experiment, load_experiment, paper_experiment
    add("Experiment.with_overrides({'x.y': 1})",
        lambda: paper_experiment().with_overrides({"x.y": 1}))
    add("Experiment.with_overrides('kp=1')", lambda: paper_experiment().with_overrides("kp=1"))
    add("Experiment.with_overrides({'controller.kp': nan})",
        lambda: paper_experiment().with_overrides({"controller.kp": NAN}))
    add("Experiment.from_dict([])", lambda: Experiment.from_dict([]))
    add("Experiment.from_dict({'controller': 3})", lambda: Experiment.from_dict({"controller": 3}))
    add("load_experiment(missing)", lambda: load_experiment("/nonexistent.toml"))
    add("load_experiment(123)", lambda: load_experiment(123))
    add("paper_experiment('lqr')", lambda: paper_experiment("lqr"))
    add("paper_experiment('ctc', plant='bullet')", lambda: paper_experiment("ctc", plant="bullet"))
    from lindelta.sweep import run_sweep
    add("run_sweep(missing, out)", lambda: run_sweep("/nonexistent.toml", "/tmp/x-never"))
    add("run_sweep(file, out, workers=-1)",
        lambda: run_sweep(str(EXAMPLES / "sweep_gains.toml"), "/tmp/x-never-2", workers=-1))
    from lindelta.motion import timing as TM
    add("time_optimal(robot, 'path', 1, 1)", lambda: TM.time_optimal(R(), "path", 1.0, 1.0))
    from lindelta.io import OutputDir
    add("OutputDir('/proc/version')", lambda: OutputDir("/proc/version"))
    add("OutputDir('/proc/x/y')", lambda: OutputDir("/proc/x/y"))
    return c


def gen_api(rng, n):
    names = [c[0] for c in _api_cases()]
    idx = list(range(len(names)))
    while len(idx) < n:
        idx += list(range(len(names)))
    return [{"i": i, "case": j, "name": names[j]} for i, j in enumerate(idx[:n])]


_API = None


def run_api(spec, case_dir: Path, ctx):
    import traceback
    import warnings

    from lindelta.errors import LindeltaError

    global _API
    if _API is None:
        _API = _api_cases()
    name, fn, arity = _API[spec["case"]]
    assert name == spec["name"], (name, spec["name"])
    cwd = os.getcwd()
    os.chdir(case_dir)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            fn()
        if caught:
            return outcome("unclean", f"accepted with a warning: {caught[0].message}")
        return outcome("wrong-outcome", "accepted without an error")
    except LindeltaError as exc:
        msg = str(exc)
        if "\n" in msg.strip() or not msg.strip():
            return outcome("unclean", f"{type(exc).__name__} with a message of "
                                      f"{len(msg.splitlines())} lines", error=msg[:300])
        return outcome("refused", f"{type(exc).__name__}: {msg[:250]}")
    except TypeError as exc:
        if arity:
            return outcome("refused", f"TypeError (arity): {exc}")
        return outcome("traceback", f"TypeError: {exc}", traceback=traceback.format_exc()[-2000:])
    except Exception as exc:  # noqa: BLE001
        return outcome("traceback", f"{type(exc).__name__}: {str(exc)[:300]}",
                       traceback=traceback.format_exc()[-2000:])
    finally:
        os.chdir(cwd)


FAMILIES = {
    "fuzz": (gen_fuzz, run_fuzz, 700),
    "plant": (gen_plant, run_plant, 235),
    "physical": (gen_physical, run_physical, 108),
    "sweep-files": (gen_sweep, run_sweep_file, 69),
    "api": (gen_api, run_api, 99),
}
