"""The messages met on a first try with a printer (issue 18, item 17):
each wrong input is named for what it is."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from lindelta import RobotParams
from lindelta.config import Experiment, load_robot
from lindelta.cycle import load_cycle_config, read_robot_file
from lindelta.errors import ConfigError, ParameterError

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT = """
[controller]
type = "ctc"
kp = 1500.0
kv = 200.0

[plant]
type = "rigid-rod"

[simulation]
duration = 0.2
"""
PLANNING = """
[actuators]
force_limit = 150.0
speed_limit = 3.0

[cycle]
payloads = [0.0, 0.5]
"""


def _write(tmp_path, text, name="f.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_cycle_reads_actuators_and_cycle_of_an_experiment_file(tmp_path):
    """An experiment file with [actuators] and [cycle] was told it has
    neither (its planning tables were dropped with the experiment)."""
    p = _write(tmp_path, EXPERIMENT + PLANNING)
    robot, spec, _ = load_cycle_config(p)
    assert robot == RobotParams.paper()
    assert spec["force_limit"] == [150.0] and spec["payloads"] == [0.0, 0.5]
    # and one without [actuators] is told exactly that
    with pytest.raises(ConfigError, match=r"\[actuators\]: missing required table"):
        load_cycle_config(_write(tmp_path, EXPERIMENT, "no_act.toml"))


def test_commands_that_need_the_robot_do_not_refuse_an_unused_trajectory(tmp_path):
    """workspace / calibrate / identify read the robot: a trajectory that
    leaves this robot's workspace (or a bad [sensor]) is not their business."""
    text = EXPERIMENT + """
[robot]
L = 0.3

[trajectory]
type = "hold"
point = [0.0, 0.0, 2.0]

[sensor]
delay = -1
"""
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError):          # the experiment itself is refused
        Experiment.from_dict(tomllib.loads(text), source=str(p))
    assert load_robot(p) == RobotParams.paper().replace(L=0.3)
    assert read_robot_file(p)[0] == RobotParams.paper().replace(L=0.3)


@pytest.mark.parametrize("key, words", [
    ("m_rod", ["m_l", "ONE rod"]),
    ("rod_mass", ["m_l"]),
    ("m_effector", ["m_p"]),
    ("arm_length", ["L"]),
    ("delta_radius", ["a - c - d"]),
])
def test_other_names_of_robot_fields_are_answered_with_lindeltas_name(tmp_path, key, words):
    """m_rod was suggested as m_load (the payload)."""
    for p, load in ((_write(tmp_path, f"[robot]\n{key} = 0.02\n", "r.toml"), read_robot_file),
                    (_write(tmp_path, EXPERIMENT + f"\n[robot]\n{key} = 0.02\n", "e.toml"),
                     load_robot)):
        with pytest.raises(ConfigError) as info:
            load(p)
        msg = str(info.value)
        assert f"[robot] {key}: unknown key" in msg and "m_load'?" not in msg, msg
        for w in words:
            assert w in msg, (w, msg)
    # a plain misspelling still gets the nearest key
    with pytest.raises(ConfigError, match="did you mean 'm_load'"):
        read_robot_file(_write(tmp_path, "[robot]\nm_lod = 0.1\n", "t.toml"))


@pytest.mark.parametrize("key, value", [("m_p", 180.0), ("m_s", 150.0), ("m_l", 12.0),
                                        ("m_load", 500.0)])
def test_masses_in_grams_are_refused_with_a_hint(tmp_path, key, value):
    with pytest.raises(ParameterError, match=r"grams.*SI units \(kg\)") as info:
        RobotParams(**{key: value})
    assert info.value.keys == (key,)
    with pytest.raises(ConfigError, match=rf"\[robot\] {key}.*grams"):
        read_robot_file(_write(tmp_path, f"[robot]\n{key} = {value}\n"))
    # the bounds: 20 kg (platform, carriage, payload), 5 kg (one rod)
    RobotParams(**{key: 5.0 if key == "m_l" else 20.0})


def test_cycle_payloads_in_grams_are_refused(tmp_path):
    p = _write(tmp_path, PLANNING.replace("[0.0, 0.5]", "[0.0, 100.0]"))
    with pytest.raises(ConfigError, match=r"\[cycle\] payloads: 100 kg.*grams"):
        load_cycle_config(p)


@pytest.mark.parametrize("extra, key", [("span = 305.0", "span"), ("height_up = 25.0", "height_up"),
                                        ("height_down = 25.0", "height_down")])
def test_cycle_lengths_in_millimetres_get_a_hint(tmp_path, extra, key):
    p = _write(tmp_path, PLANNING.replace("[cycle]", f"[cycle]\n{extra}"))
    with pytest.raises(ConfigError, match=rf"\[cycle\] {key}: .*millimetres") as info:
        load_cycle_config(p)
    assert info.value.key == key


@pytest.mark.parametrize("traj, key", [
    ({"type": "waypoints", "points": [[0, 0, 600], [100, 0, 600]], "v_max": 0.5, "a_max": 5.0},
     "points"),
    ({"type": "waypoints", "points": [[0, 0, 0.6], [0.1, 0, 0.6], [0.1, 0.1, 0.6]],
      "blend": 20.0, "v_max": 0.5, "a_max": 5.0}, "blend"),
    ({"type": "point_to_point", "start": [0, 0, 0.6], "goal": [0, 0, 700.0], "duration": 1.0},
     "goal"),
    ({"type": "pick_place", "center": [0, 0, 0.6], "span": 305.0, "height_up": 25.0,
      "v_max": 0.5, "a_max": 5.0}, "height_up"),
])
def test_trajectory_lengths_in_millimetres_get_a_hint(traj, key):
    """A blend of 20 (mm) was silently cut to 45 % of the segments; a goal
    at 700 (mm) failed on the z limits without a word on units."""
    cfg = {"controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
           "plant": {"type": "rigid-rod"}, "simulation": {"duration": 0.2}, "trajectory": traj}
    with pytest.raises(ConfigError, match=rf"\[trajectory\] {key}: .*millimetres\? lindelta "
                                          r"uses SI units"):
        Experiment.from_dict(cfg)


@pytest.mark.parametrize("table, line, key", [("actuators", "force_limt = 40.0", "force_limit"),
                                              ("cycle", "payload = [0.1]", "payloads"),
                                              ("transmission", "pully_radius = 0.006",
                                               "pulley_radius")])
def test_typos_in_planning_tables_are_flagged_by_every_command(tmp_path, table, line, key):
    """workspace read [robot] only and let a misspelt force limit through."""
    text = (ROOT / "examples" / "printer_delta.toml").read_text().replace(
        f"[{table}]", f"[{table}]\n{line}", 1)
    p = _write(tmp_path, text)
    for load in (read_robot_file, load_cycle_config):
        with pytest.raises(ConfigError, match=rf"\[{table}\] {line.split()[0]}: unknown key; did "
                                              rf"you mean '{key}'\?"):
            load(p)


@pytest.mark.parametrize("plant, key, value, allowed", [
    ("mujoco", "slider_margin", 5.0, "must be in [0, 1], got 5"),          # nonneg, hi
    ("mujoco", "hinge_margin_deg", -1.0, "must be in [0, 45], got -1"),
])
def test_a_bounded_number_names_its_whole_range(plant, key, value, allowed):
    """The campaign met "must be in [None, 1.0]": a number bounded above
    and >= 0 printed its missing lower bound as None."""
    text = EXPERIMENT.replace('type = "rigid-rod"', f'type = "{plant}"\n{key} = {value}')
    with pytest.raises(ConfigError) as info:
        Experiment.from_dict(tomllib.loads(text))
    assert allowed in str(info.value) and "None" not in str(info.value)
