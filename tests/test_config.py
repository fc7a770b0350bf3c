"""Experiment files: every class of bad input gives one ConfigError that names
the file and the key; the shipped examples load and match the paper's runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lindelta import RobotParams
from lindelta.config import SCHEMA, Experiment, build, load_experiment, paper_experiment, \
    run_experiment
from lindelta.controllers import PID, ComputedTorque
from lindelta.errors import ConfigError, LindeltaError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
EXPERIMENT_EXAMPLES = ("paper_ctc.toml", "paper_pid.toml", "payload_unknown.toml", "faults.toml")

from conftest import MINIMAL_EXPERIMENT as BASE  # noqa: E402


def write(tmp_path, text, name="x.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def load_error(tmp_path, text) -> str:
    """The one-line message of the ConfigError that loading ``text`` raises."""
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_experiment(p)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(p) + ":"), msg
    return msg


# --------------------------------------------------------------------------- #
# each class of bad input, through files: (TOML text, words the message must hold)
BAD = {
    "unknown top-level table": (
        BASE + "\n[contrller]\ntype = 'pid'\n", ["[contrller]", "did you mean [controller]"]),
    "unknown robot key (misspelt)": (
        BASE + "\n[robot]\nm_lod = 0.5\n", ["[robot] m_lod", "did you mean 'm_load'"]),
    "unknown controller key (misspelt)": (
        BASE.replace("kv = 200.0", "kv = 200.0\nkpp = 3"), ["[controller] kpp",
                                                           "did you mean 'kp'"]),
    "key of the other controller type": (
        BASE.replace("kv = 200.0", "kv = 200.0\nki = 3"), ["[controller] ki", "type = 'pid'"]),
    "unknown plant key": (
        BASE.replace('type = "rigid-rod"', 'type = "rigid-rod"\nphysicsdt = 1e-3'),
        ["[plant] physicsdt", "did you mean 'physics_dt'"]),
    "unknown simulation key": (
        BASE.replace("duration = 0.2", "duration = 0.2\ncontrol_rat = 500"),
        ["[simulation] control_rat", "did you mean 'control_rate'"]),
    "unknown sensor key": (
        BASE + "\n[sensor]\nnoise = 1e-5\n", ["[sensor] noise", "allowed keys"]),
    "unknown model_robot key": (
        BASE + "\n[controller.model_robot]\nmload = 0\n",
        ["[controller.model_robot] mload", "did you mean 'm_load'"]),
    "unknown trajectory key": (
        BASE + "\n[trajectory]\nradius = 0.01\n", ["[trajectory] radius", "allowed keys"]),
    "wrong type: string for a number": (
        BASE.replace("duration = 0.2", 'duration = "ten"'), ["[simulation] duration",
                                                            "must be a number"]),
    "wrong type: boolean for a number": (
        BASE + "\n[robot]\nm_p = true\n", ["[robot] m_p", "must be a number"]),
    "wrong type: table for a number": (
        BASE + "\n[robot.L]\nx = 1\n", ["[robot] L", "must be a number"]),
    "wrong type: list of 2 for a vector": (
        BASE + "\n[robot]\ngravity = [0, -9.81]\n", ["[robot] gravity", "list of 3"]),
    "wrong type: float for an integer": (
        BASE + "\n[sensor]\ndelay = 1.5\n", ["[sensor] delay", "integer"]),
    "wrong enum value": (
        BASE.replace('type = "rigid-rod"', 'type = "rigid_rod"'),
        ["[plant] type", "'mujoco', 'rigid-rod'", "did you mean 'rigid-rod'"]),
    "wrong gain shape": (
        BASE.replace("kp = 1500.0", "kp = [1, 2]"), ["[controller] kp", "list of 3"]),
    "missing controller table": (
        "[plant]\ntype = 'rigid-rod'\n", ["[controller]", "missing required table"]),
    "missing controller type": (
        BASE.replace('type = "ctc"\n', ""), ["[controller] type", "missing required",
                                             "'ctc'", "'pid'"]),
    "missing gain": (
        BASE.replace("kv = 200.0\n", ""), ["[controller] kv", "missing required",
                                           "requires: kp, kv"]),
    "missing PID gains": (
        BASE.replace('type = "ctc"', 'type = "pid"').replace("kv = 200.0\n", ""),
        ["[controller] ki", "requires: kp, ki, kd", "missing: ki, kd"]),
    "missing hold point": (
        BASE + "\n[trajectory]\ntype = 'hold'\n", ["[trajectory] point", "missing required"]),
    "NaN number": (
        BASE.replace("kp = 1500.0", "kp = nan"), ["[controller] kp", "finite", "nan"]),
    "infinite number": (
        BASE + "\n[robot]\nL = inf\n", ["[robot] L", "finite", "inf"]),
    "NaN inside a vector": (
        BASE + "\n[robot]\ngravity = [0, nan, 0]\n", ["[robot] gravity", "element 1", "finite"]),
    "-inf duration": (
        BASE.replace("duration = 0.2", "duration = -inf"), ["[simulation] duration", "finite"]),
    "robot: negative mass": (
        BASE + "\n[robot]\nm_s = -0.1\n", ["[robot] m_s", "cannot be built", "> 0"]),
    "robot: non-positive length": (
        BASE + "\n[robot]\na = 0\n", ["[robot] a", "cannot be built", "> 0"]),
    "robot: rods too short": (
        BASE + "\n[robot]\nL = 0.15\n", ["[robot] L", "too short"]),
    "robot: tower angles coincide": (
        BASE + "\n[robot]\ntower_angles_deg = [90, 330, 90]\n",
        ["[robot] tower_angles_deg", "coincide"]),
    "robot: z limits reversed": (
        BASE + "\n[robot]\nz_min = 0.9\nz_max = 0.4\n", ["[robot] z_min", "z_max"]),
    "model_robot: negative payload": (
        BASE + "\n[controller.model_robot]\nm_load = -1\n",
        ["[controller.model_robot] m_load", ">= 0"]),
    "w above 1": (
        BASE.replace("kv = 200.0", "kv = 200.0\nw = 1.5"), ["[controller] w", "must be in [0, 1]"]),
    "w below 0": (
        BASE.replace("kv = 200.0", "kv = 200.0\nw = -0.1"), ["[controller] w", "must be in [0, 1]"]),
    "w with the rigid-rod model": (
        BASE.replace("kv = 200.0", "kv = 200.0\nmodel = 'rigid-rod'\nw = 0.5"),
        ["[controller] w", "mass-split"]),
    "gain not positive definite (scalar)": (
        BASE.replace("kp = 1500.0", "kp = -1"), ["[controller] kp", "positive definite",
                                                 "got -1"]),
    "gain not positive definite (zero)": (
        BASE.replace("kv = 200.0", "kv = 0"), ["[controller] kv", "positive definite"]),
    "gain not positive definite (diagonal)": (
        BASE.replace("kp = 1500.0", "kp = [1500, -3, 1500]"), ["[controller] kp",
                                                              "positive definite"]),
    "gain matrix indefinite": (
        BASE.replace("kp = 1500.0", "kp = [[1, 2, 0], [2, 1, 0], [0, 0, 1]]"),
        ["[controller] kp", "positive definite", "eigenvalues"]),
    "gain matrix not symmetric": (
        BASE.replace("kp = 1500.0", "kp = [[1, 2, 0], [0, 1, 0], [0, 0, 1]]"),
        ["[controller] kp", "symmetric"]),
    "PID integral gain negative": (
        BASE.replace('type = "ctc"', 'type = "pid"').replace("kv = 200.0", "ki = -1\nkd = 1"),
        ["[controller] ki", "semi-definite"]),
    "force limit not positive": (
        BASE.replace("kv = 200.0", "kv = 200.0\nforce_limit = 0"),
        ["[controller] force_limit", "> 0"]),
    "control rate not divided by the physics step": (
        BASE.replace("duration = 0.2", "duration = 0.2\ncontrol_rate = 300"),
        ["[simulation] control_rate", "physics step", "physics_dt"]),
    "physics step longer than the control period": (
        BASE.replace('type = "rigid-rod"', 'type = "rigid-rod"\nphysics_dt = 0.004'),
        ["[simulation] control_rate", "not a whole multiple"]),
    "duration zero": (
        BASE.replace("duration = 0.2", "duration = 0"), ["[simulation] duration", "> 0"]),
    "duration negative": (
        BASE.replace("duration = 0.2", "duration = -1"), ["[simulation] duration", "> 0"]),
    "duration not a whole number of periods": (
        BASE.replace("duration = 0.2", "duration = 0.0005"),
        ["[simulation] duration", "whole number of control periods"]),
    "control rate negative": (
        BASE.replace("duration = 0.2", "duration = 0.2\ncontrol_rate = -10"),
        ["[simulation] control_rate", "> 0"]),
    "physics step zero": (
        BASE.replace('type = "rigid-rod"', 'type = "rigid-rod"\nphysics_dt = 0'),
        ["[plant] physics_dt", "> 0"]),
    "negative friction": (
        BASE.replace('type = "rigid-rod"', 'type = "rigid-rod"\nviscous = [1, -1, 1]'),
        ["[plant] viscous", "element 1", ">= 0"]),
    "sensor dropout of 1": (
        BASE + "\n[sensor]\ndropout = 1.0\n", ["[sensor] dropout", "must be in [0, 1)"]),
    "start not a point": (
        BASE.replace("duration = 0.2", "duration = 0.2\nstart = 'home'"),
        ["[simulation] start", "'paper'", "'reference'"]),
    "start outside the workspace": (
        BASE.replace("duration = 0.2", "duration = 0.2\nstart = [0, 0, 2.0]"),
        ["[simulation] start", "z limits"]),
    "trajectory leaves the workspace (z)": (
        BASE.replace("duration = 0.2", "duration = 10.0") + "\n[trajectory]\nv = 0.06\n",
        ["[trajectory]", "t = 8.517 s", "z = ", "outside the z limits"]),
    "trajectory unreachable (radius)": (
        BASE + "\n[trajectory]\nr0 = 0.3\n",
        ["[trajectory]", "t = 0 s", "unreachable"]),
    "trajectory near a singularity": (
        # y = y_c + r0 cos(2 t) reaches -0.1685 m (a rod of chain 3 nearly
        # perpendicular to its rail, R - L = -0.16851 m) near t = pi/2
        BASE.replace("duration = 0.2", "duration = 2.0")
        + "\n[trajectory]\nr0 = 0.02\na = 0.0\ny_c = -0.1485\nz0 = 0.5\nv = 0.0\n",
        ["[trajectory]", "t = 1.5", "near-singular", "cond(J)"]),
    "hold point outside the workspace": (
        BASE + "\n[trajectory]\ntype = 'hold'\npoint = [0, 0, 0.1]\n",
        ["[trajectory]", "t = 0 s", "p = [0, 0, 0.1]", "outside the z limits"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_file_and_key(tmp_path, case):
    text, words = BAD[case]
    msg = load_error(tmp_path, text)
    for w in words:
        assert w in msg, f"{case}: {w!r} not in {msg!r}"


def test_file_that_does_not_exist(tmp_path):
    p = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=r"nope\.toml: config file does not exist"):
        load_experiment(p)


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(ConfigError, match="is a directory"):
        load_experiment(tmp_path)


@pytest.mark.parametrize("text, where", [
    ("[controller\ntype = 'ctc'\n", "line 1"),
    ("[controller]\ntype = ctc\n", "line 2, column 8"),
    ("[controller]\nkp = 1\nkp = 2\n", "line 3"),
    ("\x00\x01binary", "line 1"),
])
def test_file_that_is_not_toml(tmp_path, text, where):
    msg = load_error(tmp_path, text)
    assert "not a valid TOML file" in msg and where in msg, msg


def test_file_that_is_not_utf8(tmp_path):
    p = tmp_path / "x.toml"
    p.write_bytes(b"description = '\xff\xfe'\n")
    with pytest.raises(ConfigError, match="not a TOML file: not valid UTF-8"):
        load_experiment(p)


def test_from_dict_names_its_source():
    with pytest.raises(ConfigError, match=r"^sweep run 7: \[controller\] kp: must be positive"):
        Experiment.from_dict({"controller": {"type": "ctc", "kp": -1, "kv": 1}},
                             source="sweep run 7")
    with pytest.raises(ConfigError, match=r"^<dict>: a configuration must be a table"):
        Experiment.from_dict([1, 2])


def test_trajectory_check_names_first_time_and_point(tmp_path):
    """The failure time is the first control tick whose point leaves the
    workspace: z0 + v t > z_max first at t = (z_max - z0) / v."""
    msg = load_error(tmp_path, BASE.replace("duration = 0.2", "duration = 10.0")
                     + "\n[trajectory]\nv = 0.06\n")
    t_first = math.ceil((0.8521 - 0.3411) / 0.06 * 1000) / 1000
    assert f"t = {t_first:.6g} s" in msg, msg
    assert "before simulating" in msg


# --------------------------------------------------------------------------- #
def test_examples_match_the_paper():
    for ctl in ("ctc", "pid"):
        ex = load_experiment(EXAMPLES / f"paper_{ctl}.toml")
        assert ex.resolved == paper_experiment(ctl).resolved
        assert ex.robot == RobotParams.paper()


def test_every_example_loads_and_builds_on_the_rigid_rod_plant():
    for name in EXPERIMENT_EXAMPLES:
        path = EXAMPLES / name
        ex = load_experiment(path).with_overrides({"plant.type": "rigid-rod"})
        plant, controller, traj, kw = build(ex)
        assert plant.name == "rigid-rod"
        assert isinstance(controller, (ComputedTorque, PID))
        assert kw["duration"] == 10.0 and kw["check_workspace"] is False


def test_payload_unknown_to_the_controller():
    ex = load_experiment(EXAMPLES / "payload_unknown.toml").with_overrides(
        {"plant.type": "rigid-rod"})
    assert ex.robot.m_load == 0.5 and ex.model_robot.m_load == 0.0
    plant, controller, _, _ = build(ex)
    assert plant.robot.m_load == 0.5
    assert controller.model.robot.m_load == 0.0
    # the mass-split model's lumped platform mass is that of the unloaded robot
    assert controller.model.mp_bar == pytest.approx(0.18 + 6 * 0.5 * 0.08)


def test_faults_example_sets_every_fault():
    ex = load_experiment(EXAMPLES / "faults.toml").with_overrides({"plant.type": "rigid-rod"})
    plant, controller, _, kw = build(ex)
    assert np.allclose(controller.force_limit, 20.0)
    assert np.allclose(kw["force_limit"], 20.0)
    assert np.allclose(plant.viscous, 2.0) and np.allclose(plant.coulomb, [0.3, 0.3, 0.5])
    s = kw["sensor"]
    assert (s.position_noise, s.quantization, s.delay, s.dropout, s.seed) == \
        (1e-5, 1e-6, 2, 0.01, 12345)


def test_resolved_is_complete_json_and_round_trips():
    ex = load_experiment(EXAMPLES / "faults.toml")
    r = ex.resolved
    assert json.loads(json.dumps(r)) == r
    for table, spec in SCHEMA.items():
        keys = dict(spec["common"])
        if "by_type" in spec:
            keys.update(spec["by_type"][r[table]["type"]])
        for k, key in keys.items():
            if key.default is not None or k == "force_limit":
                assert k in r[table], f"[{table}] {k} missing from resolved"
    again = Experiment.from_dict(r, source="resolved")
    assert again.resolved == r
    r["controller"]["kp"] = -5  # resolved is a copy: the experiment is unchanged
    assert ex.resolved["controller"]["kp"] == 1500.0


def test_with_overrides_validates_like_a_file():
    ex = paper_experiment("ctc", plant="rigid-rod")
    new = ex.with_overrides({"controller.kp": 2000, "robot.m_load": 0.3})
    assert new.resolved["controller"]["kp"] == 2000.0
    assert new.robot.m_load == 0.3 and new.model_robot.m_load == 0.3  # model follows robot
    mism = ex.with_overrides({"robot.m_load": 0.3, "controller.model_robot.m_load": 0.0})
    assert mism.robot.m_load == 0.3 and mism.model_robot.m_load == 0.0
    assert ex.resolved["controller"]["kp"] == 1500.0  # the original is untouched
    with pytest.raises(ConfigError, match=r"\[controller\] kp: must be positive definite"):
        ex.with_overrides({"controller.kp": -1})
    with pytest.raises(ConfigError, match=r"\[robot\] m_lod: unknown key; did you mean 'm_load'"):
        ex.with_overrides({"robot.m_lod": 0.3})
    with pytest.raises(ConfigError, match=r"unknown table \[contrller\]; did you mean"):
        ex.with_overrides({"contrller.kp": 1})
    with pytest.raises(ConfigError, match="must be dotted"):
        ex.with_overrides({"kp": 1})
    with pytest.raises(ConfigError, match=r"controller\.kp is not a table"):
        ex.with_overrides({"controller.kp.x": 1})


def test_paper_experiment_values():
    c = paper_experiment("ctc").resolved
    assert (c["controller"]["kp"], c["controller"]["kv"], c["controller"]["w"]) == \
        (1500.0, 200.0, 0.5)
    assert c["controller"]["model"] == "mass-split" and c["plant"]["type"] == "mujoco"
    p = paper_experiment("pid", plant="rigid-rod").resolved
    assert (p["controller"]["kp"], p["controller"]["ki"], p["controller"]["kd"]) == \
        (2500.0, 200.0, 350.0)
    assert p["simulation"] == {"duration": 10.0, "control_rate": 1000.0, "start": "paper",
                               "force_limit": None, "external_force": None, "engine": "auto",
                               "max_tracking_error": 0.05}
    assert p["trajectory"] == {"type": "helix", "r0": 0.025, "a": 2.0, "b": 2.0,
                               "z0": 0.3411, "v": 0.02, "x_c": 0.0, "y_c": 0.0}
    with pytest.raises(ConfigError):
        paper_experiment("lqr")


def test_run_experiment_matches_a_direct_simulation():
    """The config path builds exactly the objects one would build by hand."""
    from lindelta import Helix, MassSplitModel, RigidRodPlant, simulate

    ex = paper_experiment("ctc", plant="rigid-rod").with_overrides({"simulation.duration": 0.3})
    res = run_experiment(ex)
    robot = RobotParams.paper()
    ref = simulate(RigidRodPlant(robot), ComputedTorque(MassSplitModel(robot, 0.5), 1500, 200),
                   Helix.paper(), 0.3)
    assert res.complete and res.t.size == 301
    np.testing.assert_array_equal(res.q, ref.q)
    np.testing.assert_array_equal(res.f, ref.f)


def test_errors_are_lindelta_errors():
    assert issubclass(ConfigError, LindeltaError)


def test_docs_list_every_key_with_its_default():
    doc = (ROOT / "docs" / "configuration.md").read_text()
    sections = {s.split("]", 1)[0]: s for s in doc.split("\n### [")[1:]}
    for table, spec in SCHEMA.items():
        assert table in sections, f"no section for [{table}]"
        rows = [ln for ln in sections[table].splitlines() if ln.startswith("| `")]
        groups = [spec["common"]] + list(spec.get("by_type", {}).values())
        for keys in groups:
            for k, key in keys.items():
                row = [r for r in rows if r.startswith(f"| `{k}` |")]
                assert row, f"[{table}] {k} is not documented"
                if key.required:
                    assert any("required" in r for r in row), f"[{table}] {k}"
                elif key.default is not None:
                    assert any(f"`{json.dumps(key.default)}`" in r for r in row), \
                        f"default of [{table}] {k} not in {row}"
    assert "## Errors and limits" in doc


# --------------------------------------------------------------------------- #
def test_robot_only_file_loads_with_load_robot(tmp_path):
    from lindelta.config import load_robot

    p = write(tmp_path, "description = 'a longer robot'\n[robot]\nL = 0.4\nm_load = 0.25\n")
    robot = load_robot(p)
    assert robot == RobotParams.paper().replace(L=0.4, m_load=0.25)
    # the experiment loader still requires [controller] for the same file
    with pytest.raises(ConfigError, match=r"\[controller\]: missing required table"):
        load_experiment(p)
    # no [robot] at all: Table I
    assert load_robot(write(tmp_path, "description = 'x'\n", "empty.toml")) == RobotParams.paper()
    # a whole experiment file gives its robot
    assert load_robot(EXAMPLES / "payload_unknown.toml") == \
        load_experiment(EXAMPLES / "payload_unknown.toml").robot


@pytest.mark.parametrize("text, words", [
    ("[robot]\nm_lod = 0.5\n", ["[robot] m_lod", "did you mean 'm_load'"]),
    ("[robot]\nz_max = 0.2\n", ["[robot] z_min, z_max", "z_min < z_max"]),
    ("[robot]\nL = 'long'\n", ["[robot] L", "must be a number"]),
    ("[robt]\nL = 0.4\n", ["[robt]", "did you mean [robot]"]),
    ("robot = 3\n", ["[robot] must be a table"]),
    ("[robot\n", ["not a valid TOML file", "line 1"]),
    # (a whole experiment file gives its [robot] only: tests/test_config_messages.py)
])
def test_load_robot_bad_input_names_file_and_key(tmp_path, text, words):
    from lindelta.config import load_robot

    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_robot(p)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(p) + ":"), msg
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize("override, key", [
    ({"robot.z_max": 0.2}, "[robot] z_min, z_max:"),
    ({"robot.z_min": 0.9}, "[robot] z_min, z_max:"),
    ({"robot.c": 0.5}, "[robot] a, c, d:"),
    ({"robot.L": 0.1}, "[robot] L, a, c, d:"),
    ({"robot.rod_radius": 0.2}, "[robot] rod_radius, L:"),
    ({"robot.m_s": -1}, "[robot] m_s:"),
    ({"robot.tower_angles_deg": [0, 0.5, 120]}, "[robot] tower_angles_deg:"),
    ({"controller.model_robot.z_max": 0.1}, "[controller.model_robot] z_min, z_max:"),
])
def test_robot_errors_name_the_keys_of_the_failing_check(override, key):
    """The key named is the one (or the ones) the failing RobotParams check is about."""
    ex = paper_experiment("ctc", plant="rigid-rod")
    with pytest.raises(ConfigError) as info:
        ex.with_overrides(override)
    assert key in str(info.value), str(info.value)


@pytest.mark.parametrize("key, value, words", [
    ("r0", 1e308, ["t = 0 s", "far outside the workspace"]),
    ("z0", 1e308, ["t = 0 s", "far outside the workspace"]),
    ("x_c", -1e308, ["t = 0 s", "p = [-1e+308, 0.025, 0.3411] m"]),
    ("v", 1e308, ["t = 0.001 s", "1e+305"]),
    # a * t overflows to inf and sin(inf) is NaN: refused, not passed on
    ("a", 1e308, ["not finite"]),
])
def test_absurd_trajectory_values_refused_without_numpy_warnings(key, value, words):
    import warnings

    ex = paper_experiment("ctc", plant="rigid-rod")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ConfigError) as info:
            ex.with_overrides({f"trajectory.{key}": value})
    msg = str(info.value)
    assert "[trajectory]" in msg and "before simulating" in msg and "\n" not in msg, msg
    for w in words:
        assert w in msg, (w, msg)


def test_ordinary_workspace_failure_before_an_absurd_sample_is_reported_first(tmp_path):
    """v = 1e4 m/s: at t = 0 the point is fine, at t = 1 ms it is 10 m up:
    the first failure is the z limit at t = 1 ms, not 'far outside'."""
    msg = load_error(tmp_path, BASE + "\n[trajectory]\nv = 1e4\n")
    assert "t = 0.001 s" in msg and "outside the z limits" in msg, msg
    msg = load_error(tmp_path, BASE + "\n[trajectory]\nv = 1e6\n")
    assert "t = 0.001 s" in msg and "far outside the workspace" in msg, msg


def test_suggestions_come_from_the_shared_helper(tmp_path):
    """Unknown tables, top-level keys and choices are suggested by
    lindelta._util.nearest (close spelling, else the same name in another case)."""
    msg = load_error(tmp_path, BASE.replace('type = "rigid-rod"', 'type = "Rigid-Rod"'))
    assert "[plant] type" in msg and "(did you mean 'rigid-rod'?)" in msg
    msg = load_error(tmp_path, BASE.replace('type = "rigid-rod"', 'type = "MUJOCO"'))
    assert "(did you mean 'mujoco'?)" in msg
    msg = load_error(tmp_path, BASE.replace('type = "rigid-rod"', 'type = "zzzz"'))
    assert "did you mean" not in msg and "'mujoco', 'rigid-rod'" in msg
    msg = load_error(tmp_path, 'descriptoin = "x"\n' + BASE)
    assert "unknown top-level key 'descriptoin'; did you mean 'description'?" in msg
    msg = load_error(tmp_path, BASE + "\n[SIMULATION]\nduration = 0.2\n")
    assert "unknown table [SIMULATION]; did you mean [simulation]?" in msg
    msg = load_error(tmp_path, BASE + "\n[qqqq]\nx = 1\n")
    assert "unknown table [qqqq]; allowed: [" in msg
