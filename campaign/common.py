"""Shared pieces of the hostile campaign: running the CLI in-process, TOML
writing, user-file planting, and the independent checks of a result directory.

Nothing here trusts a run's own flags: a run that says it is complete is
checked against its time series (see :func:`verify_complete`).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import shutil
import traceback
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

#: outcome classes that are failures of lindelta (the rest are outcomes)
FAILURES = ("traceback", "hang", "false-complete", "files-lost", "unclean", "wrong-outcome")


def outcome(cls, detail="", **kw):
    d = {"class": cls, "detail": " ".join(str(detail).split())[:600]}
    d.update(kw)
    return d


# --------------------------------------------------------------------------- #
# TOML writing (the campaign writes hostile values that no TOML library emits)
def toml_key(k) -> str:
    return json.dumps(str(k), ensure_ascii=True)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=True)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(str(v))


def toml_dumps(d: dict, prefix=()) -> str:
    lines = []
    for k, v in d.items():
        if not isinstance(v, dict):
            lines.append(f"{toml_key(k)} = {toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            path = prefix + (k,)
            lines.append("")
            lines.append("[" + ".".join(toml_key(x) for x in path) + "]")
            sub = toml_dumps(v, path)
            lines.append(sub)
    return "\n".join(lines) + ("\n" if not prefix else "")


# --------------------------------------------------------------------------- #
# the CLI in-process
def run_cli(argv):
    """``lindelta.cli.main(argv)`` in this process: (exit status or None,
    stdout, stderr, traceback text or None, warnings)."""
    from lindelta import cli

    out, err = io.StringIO(), io.StringIO()
    tb = None
    rc = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = cli.main(list(argv))
            except SystemExit as exc:
                rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except BaseException:  # noqa: BLE001 - anything else is a finding
                tb = traceback.format_exc()
    warns = [f"{w.category.__name__}: {w.message}" for w in caught]
    return rc, out.getvalue(), err.getvalue(), tb, warns


def _stderr_lines(err: str) -> list:
    """stderr lines that are not tqdm's progress bar."""
    keep = []
    for chunk in err.replace("\r", "\n").splitlines():
        s = chunk.strip()
        if not s:
            continue
        if "|" in s and ("run/s" in s or "s/run" in s or "?run" in s):
            continue
        keep.append(s)
    return keep


def classify_exit(rc, err, tb, warns, allowed=(0, 1, 2)):
    """Outcome of an in-process CLI call, or None when it exited cleanly with
    a status in ``allowed`` (the caller then checks the outputs)."""
    if tb is not None:
        return outcome("traceback", tb.strip().splitlines()[-1], traceback=tb[-3000:])
    if "Traceback" in err:
        return outcome("traceback", "traceback on stderr", stderr=err[-3000:])
    if rc not in allowed:
        return outcome("wrong-outcome", f"exit status {rc}", stderr=err[-1500:])
    lines = _stderr_lines(err)
    if rc in (1, 2, 130):
        errs = [ln for ln in lines if ln.startswith("lindelta") and ": error:" in ln]
        if not errs:
            return outcome("unclean", f"exit {rc} without a 'lindelta: error:' line",
                           stderr=err[-1500:])
        # argparse's usage block (wrapped over several lines) precedes its error line
        usage = set()
        if lines and lines[0].startswith("usage:") and errs:
            usage = set(lines[:lines.index(errs[0])])
        others = [ln for ln in lines if ln not in errs and ln not in usage]
        if len(errs) != 1 or others:
            return outcome("unclean", f"exit {rc}: more than one line on stderr",
                           stderr=err[-1500:])
    elif rc == 0:
        if lines:
            return outcome("unclean", "exit 0 with output on stderr", stderr=err[-1500:])
    if warns:
        return outcome("unclean", f"warning: {warns[0]}", warnings=warns[:5])
    return None


def error_line(err: str) -> str:
    for ln in _stderr_lines(err):
        if ": error:" in ln:
            return ln
    return ""


# --------------------------------------------------------------------------- #
# user files
USER_FILES = (".results.json.backup.tmp", ".timeseries.csv.v1.tmp", "notes.txt",
              ".RUNNING.x.tmp", "results.json.bak", ".lindelta-output.user.tmp")


def plant_user_files(d: Path, rng, with_journal: bool = True) -> dict:
    """Write the user's own files into ``d``; returns name -> sha256.

    With ``with_journal`` and an earlier lindelta output in ``d``, also write
    a temporaries journal as a killed lindelta run leaves it: one genuine
    leftover temporary (recorded with its inode: lindelta may remove it) and
    the user's look-alike names recorded with inodes that are not theirs
    (they must survive)."""
    d.mkdir(parents=True, exist_ok=True)
    sums = {}
    for name in USER_FILES:
        data = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 300)))
        (d / name).write_bytes(data)
        sums[name] = hashlib.sha256(data).hexdigest()
    if with_journal and (d / ".lindelta-output").exists():
        from lindelta.io import TEMPS, _TEMPS_HEAD

        left = d / ".results.json.killedrun.tmp"
        left.write_text("half a file")
        st = os.stat(left)
        recs = [{"+": left.name, "dev": st.st_dev, "ino": st.st_ino}]
        for name in USER_FILES[:2]:
            recs.append({"+": name, "dev": st.st_dev, "ino": st.st_ino + 7919})
        (d / TEMPS).write_text(_TEMPS_HEAD + "\n" + "".join(json.dumps(r) + "\n" for r in recs))
    return sums


def lost_user_files(d: Path, sums: dict) -> list:
    lost = []
    for name, h in sums.items():
        p = d / name
        try:
            if hashlib.sha256(p.read_bytes()).hexdigest() != h:
                lost.append(f"{name} changed")
        except OSError:
            lost.append(f"{name} missing")
    return lost


def prepare_out(d: Path, rng, reference: Path | None, p_prior: float = 0.5) -> dict:
    """A --force output directory: sometimes an earlier run's outputs (a copy
    of ``reference``), always the user's files. Returns their checksums."""
    if reference is not None and rng.random() < p_prior:
        shutil.copytree(reference, d, dirs_exist_ok=True)
    return plant_user_files(d, rng)


# --------------------------------------------------------------------------- #
# strict reading and independent checks of a result directory
def _reject(token):
    raise ValueError(f"non-standard JSON constant {token}")


def strict_json(path: Path):
    return json.loads(path.read_text(), parse_constant=_reject)


def read_csv(path: Path):
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    header = lines[0].split(",")
    if len(lines) == 1:
        return header, np.empty((0, len(header)))
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]], dtype=float)
    return header, data


def _limit(v):
    if v is None:
        return np.full(3, np.inf)
    a = np.asarray(v, dtype=float).reshape(-1)
    return np.broadcast_to(a, (3,)).astype(float) if a.size in (1, 3) else np.full(3, np.inf)


def verify_complete(out: Path, doc: dict) -> list:
    """Violations of a run that results.json calls complete, recomputed from
    its time series CSV and its resolved configuration (never from the run's
    own flags): every sample finite, the whole duration, platform z within
    [z_min, z_max] plus the loop's 2 % margin, sliders within their stroke
    (and MuJoCo's slider range), forces within every force limit, the
    tracking error within its bound, the MuJoCo diagnostics within their
    limits, and the reported largest force equal to the applied one."""
    v = []
    for name, run in doc["runs"].items():
        if not run.get("complete"):
            v.append(f"run {name}: complete document with an incomplete run")
            continue
        cfg = run["config"]
        rob, sim, plant, ctrl = cfg["robot"], cfg["simulation"], cfg["plant"], cfg["controller"]
        header, data = read_csv(out / run["timeseries"])
        col = {h: i for i, h in enumerate(header)}

        def cols(*names):
            return data[:, [col[n] for n in names]]

        t = data[:, col["t_s"]]
        q = cols("q1_m", "q2_m", "q3_m")
        p = cols("p_x_m", "p_y_m", "p_z_m")
        pr = cols("p_ref_x_m", "p_ref_y_m", "p_ref_z_m")
        f = cols("f1_n", "f2_n", "f3_n")
        dur, rate = float(sim["duration"]), float(sim["control_rate"])
        n_exp = int(round(dur * rate)) + 1
        if len(t) != n_exp:
            v.append(f"{len(t)} samples, {n_exp} expected")
        if len(t) and abs(t[-1] - dur) > 1e-6 * max(1.0, dur):
            v.append(f"last sample at t = {t[-1]} s, duration {dur} s")
        if not np.isfinite(data).all():
            bad = [header[j] for j in range(data.shape[1]) if not np.isfinite(data[:, j]).all()]
            v.append(f"non-finite samples in {bad[:5]}")
        zmin, zmax = float(rob["z_min"]), float(rob["z_max"])
        m = 0.02 * (zmax - zmin)
        z = p[:, 2]
        if np.nanmin(z) < zmin - m or np.nanmax(z) > zmax + m:
            v.append(f"platform z in [{np.nanmin(z):.6g}, {np.nanmax(z):.6g}] m, workspace "
                     f"[{zmin}, {zmax}] m +- {m:.3g}")
        # q_min / q_max: one number or one per rail
        if rob.get("q_min") is not None and (np.nanmin(q, axis=0)
                                             < np.asarray(rob["q_min"], float)).any():
            v.append(f"slider below q_min: {np.nanmin(q, axis=0).tolist()} < {rob['q_min']}")
        if rob.get("q_max") is not None and (np.nanmax(q, axis=0)
                                             > np.asarray(rob["q_max"], float)).any():
            v.append(f"slider above q_max: {np.nanmax(q, axis=0).tolist()} > {rob['q_max']}")
        lim = np.minimum(np.minimum(_limit(sim.get("force_limit")), _limit(ctrl.get("force_limit"))),
                         _limit(plant.get("ctrlrange")))
        over = np.abs(f) > lim * (1 + 1e-9) + 1e-12
        if over.any():
            v.append(f"force beyond its limit {lim.tolist()} N: max |f| "
                     f"{np.nanmax(np.abs(f), axis=0).tolist()}")
        err = np.linalg.norm(pr - p, axis=1)
        bound = float(sim.get("max_tracking_error", 0.05)) + err[0]
        if np.nanmax(err) > bound * (1 + 1e-9):
            v.append(f"tracking error {np.nanmax(err):.6g} m beyond the bound {bound:.6g} m")
        met = run.get("metrics", {})
        mf = met.get("max_abs_force_n")
        if isinstance(mf, (int, float)) and len(f):
            if abs(mf - np.nanmax(np.abs(f))) > 1e-6 * max(1.0, abs(mf)):
                v.append(f"max_abs_force_n {mf} != largest applied |f| {np.nanmax(np.abs(f))}")
        simd = run.get("simulation", {}).get("plant", {})
        if "slider_range_m" in simd:
            # one [lo, hi] for all rails, or one per rail (per-rail strokes)
            rng = np.broadcast_to(np.asarray(simd["slider_range_m"], float), (3, 2))
            if ((np.nanmin(q, axis=0) <= rng[:, 0]) | (np.nanmax(q, axis=0) >= rng[:, 1])).any():
                v.append(f"slider at MuJoCo's slider range {rng.tolist()} m: q in "
                         f"{np.nanmin(q, axis=0).tolist()} .. {np.nanmax(q, axis=0).tolist()}")
        for c, key in (("constraint_residual_m", "residual_limit"),
                       ("platform_tilt_rad", "tilt_limit")):
            if c in col and plant.get(key) is not None:
                mx = np.nanmax(np.abs(data[:, col[c]]))
                if mx > float(plant[key]) * (1 + 1e-9):
                    v.append(f"{c} {mx:.6g} beyond {key} {plant[key]}")
    return v


def check_sim_dir(out: Path, rc: int) -> list:
    """Problems of a simulate output after exit 0 (complete) or 1/130
    (incomplete): the state, strict JSON, completeness against the exit
    status, and for a complete run :func:`verify_complete`. Returns
    (class, detail) pairs."""
    probs = []
    if (out / "RUNNING").exists():
        probs.append(("unclean", "RUNNING left"))
    try:
        doc = strict_json(out / "results.json")
    except (OSError, ValueError) as exc:
        return probs + [("unclean", f"results.json unreadable as strict JSON: {exc}")]
    complete = doc.get("complete")
    if rc == 0 and complete is not True:
        probs.append(("wrong-outcome", "exit 0 but results.json is not complete"))
    if rc in (1, 130) and complete is not False:
        probs.append(("false-complete", f"exit {rc} but results.json says complete"))
    if rc in (1, 130) and not doc.get("message"):
        probs.append(("unclean", "incomplete run without a message"))
    if complete is True:
        try:
            viol = verify_complete(out, doc)
        except (OSError, KeyError, ValueError, IndexError) as exc:
            viol = [f"cannot check the time series: {type(exc).__name__}: {exc}"]
        probs += [("false-complete", x) for x in viol]
    return probs
