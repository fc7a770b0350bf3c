"""One resolver: every table of every input file is resolved by
lindelta.schema (Schema.resolve, Tagged for a table with a type), and a
user's own controller resolves exactly like a built-in."""

from __future__ import annotations

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import SCHEMA, Experiment, resolve_table
from lindelta.errors import ConfigError, ParameterError
from lindelta.schema import REQUIRED, Field, Schema, Tagged, choice, real, table_path


@ld.law
def _user_pd_law(t, q, qd, qr, qdr, qddr, params, state, f):
    for i in range(3):
        f[i] = params[0] * (qr[i] - q[i]) + params[1] * (qdr[i] - qd[i])
    return 0


def _declare_user_pd():
    class UserPD(ld.Controller):
        """A controller declared by its schema alone (no __init__ of its own)."""

        name = "test-user-pd"
        summary = "a user's PD (a test)"
        law = _user_pd_law
        schema = Schema(kp=Field(real(positive=True), REQUIRED, "N/m", "stiffness"),
                        kd=Field(real(nonneg=True), 0.0, "N s/m", "damping"))

        def pack(self):
            return np.array([self.kp, self.kd])
    return UserPD


@pytest.fixture
def UserPD():
    """The user's controller, registered for one test (the registry is global)."""
    from lindelta.controllers import CONTROLLERS
    from lindelta.schema import registered

    cls = _declare_user_pd()
    yield cls
    CONTROLLERS.remove(cls.name)
    registered()


@pytest.fixture
def fresh_schema():
    """The configuration schema rebuilt at the start and at the end of a test
    that patches a field (SCHEMA keeps its tables while the registries stay
    the same): put this fixture after monkeypatch."""
    from lindelta.schema import registered

    registered()
    yield
    registered()


BASE = {"plant": {"type": "rigid-rod"}, "simulation": {"duration": 0.05}}


def test_a_users_controller_is_a_configurable_resolved_like_a_built_in(UserPD):
    c = UserPD(kp=100, kd=2)
    assert (c.kp, c.kd) == (100.0, 2.0) and c.config() == {"type": "test-user-pd", "kp": 100.0,
                                                           "kd": 2.0}
    assert c.params.tolist() == [100.0, 2.0]
    with pytest.raises(ParameterError) as info:
        UserPD(kp=-1)
    assert info.value.keys == ("kp",) and "must be > 0, got -1" in str(info.value)
    ex = Experiment.from_dict({"controller": {"type": "test-user-pd", "kp": 500}, **BASE})
    assert ex.resolved["controller"] == {"type": "test-user-pd", "kp": 500.0, "kd": 0.0}
    # the same messages as for a built-in, from the same resolver
    for ctl, words in (({"type": "test-user-pd", "kp": -5}, "[controller] kp: must be > 0"),
                       ({"type": "test-user-pd", "kp": 1, "kdd": 1},
                        "[controller] kdd: unknown key; did you mean 'kd'?"),
                       ({"type": "test-user-pd"}, "[controller] kp: missing required key"),
                       ({"type": "test-user-pd", "kp": 1, "ki": 1},
                        "[controller] ki: is not a key of type = 'test-user-pd' (it belongs to "
                        "type = 'pid')")):
        with pytest.raises(ConfigError) as info:
            Experiment.from_dict({"controller": ctl, **BASE})
        assert words in str(info.value), str(info.value)
        assert info.value.table == "controller"
    assert "test-user-pd" in SCHEMA.table("controller").markdown()


def test_a_value_of_the_config_path_is_checked_once_for_a_schema_only_controller(
        UserPD, monkeypatch, fresh_schema):
    """from_config takes the resolved values as they are."""
    calls = []
    orig = UserPD.schema["kp"].check

    def counting(v):
        calls.append(v)
        return orig(v)
    monkeypatch.setitem(UserPD.schema.fields, "kp", Field(counting, REQUIRED, "N/m", "stiffness"))
    from lindelta import config
    ex = Experiment.from_dict({"controller": {"type": "test-user-pd", "kp": 7.0}, **BASE})
    config.build(ex)
    # once when the file is read; the loader's cross-check and build() build from it
    assert calls == [7.0], calls


@pytest.mark.parametrize("cls_name, ctl", [
    ("ComputedTorque", {"type": "ctc", "kp": 1500.0, "kv": 200.0}),
    ("PID", {"type": "pid", "kp": 1500.0, "ki": 0.0, "kd": 10.0}),
])
def test_a_built_in_gain_from_a_file_is_checked_once(monkeypatch, fresh_schema, cls_name, ctl):
    """The [controller] table is resolved by the controller's schema; the
    controller built from it (at load and by build()) takes the values as
    checked (Controller.from_checked)."""
    from lindelta import config, controllers

    cls = getattr(controllers, cls_name)
    calls = []
    f = cls.schema["kp"]

    def counting(v):
        calls.append(v)
        return f.check(v)
    monkeypatch.setitem(cls.schema.fields, "kp", Field(counting, f.default, f.unit, f.doc))
    ex = Experiment.from_dict({"controller": ctl, **BASE})
    c = config.build(ex)[1]
    assert calls == [1500.0], calls
    assert np.allclose(c.kp, np.eye(3) * 1500.0)
    # from Python, the same field checks the argument (once)
    calls.clear()
    with pytest.raises(ParameterError, match=rf"{cls_name}\.kp must be positive definite"):
        if cls_name == "PID":
            cls(-1.0, 0.0, 0.0)
        else:
            from lindelta.dynamics import MassSplitModel
            cls(MassSplitModel(ld.RobotParams.paper()), -1.0, 200.0)
    assert calls == [-1.0]


def test_a_trajectory_and_a_sensor_from_a_file_are_checked_once(monkeypatch, fresh_schema):
    from lindelta.sensor import SensorModel
    from lindelta.trajectories import TRAJECTORIES

    calls = []
    for sch, key in ((TRAJECTORIES["helix"].schema, "r0"), (SensorModel.schema, "delay")):
        f = sch[key]

        def counting(v, f=f):
            calls.append(v)
            return f.check(v)
        monkeypatch.setitem(sch.fields, key, Field(counting, f.default, f.unit, f.doc))
    ex = Experiment.from_dict({"controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
                               "trajectory": {"r0": 0.02}, "sensor": {"delay": 1}, **BASE})
    assert calls == [0.02, 1], calls
    assert ex.trajectory.r0 == 0.02 and ex.sensor.delay == 1


def test_nested_tables_and_tagged_tables():
    inner = Schema(m=Field(real(nonneg=True), 0.0, "kg", "a mass")).with_options(partial=True)
    outer = Schema(x=Field(real(), 1.0, "m", "a length")).with_options(tables={"sub": inner})
    assert outer.resolve({"sub": {"m": 2}}) == {"x": 1.0, "sub": {"m": 2.0}}
    assert outer.resolve({}) == {"x": 1.0}
    with pytest.raises(ParameterError) as info:
        outer.resolve({"sub": {"mm": 1}}, owner="t")
    assert table_path(info.value) == ("sub",) and info.value.keys == ("mm",)
    with pytest.raises(ConfigError, match=r"^f\.toml: \[t\.sub\] m: must be >= 0, got -1$"):
        resolve_table(outer, {"sub": {"m": -1}}, "f.toml", "t")
    kinds = Tagged(Field(choice("a", "b"), "a", "", "the kind"),
                   {"a": Schema(p=Field(real(), REQUIRED, "", "")),
                    "b": Schema(q=Field(real(), 0.0, "", ""))})
    assert kinds.resolve({"p": 1}) == {"type": "a", "p": 1.0}
    assert kinds.resolve({"type": "b"}) == {"type": "b", "q": 0.0}
    with pytest.raises(ParameterError, match="it belongs to type = 'b'"):
        kinds.resolve({"p": 1, "q": 2})
    with pytest.raises(ParameterError, match="type = 'a' requires: p"):
        kinds.resolve({})
    with pytest.raises(ParameterError, match="did you mean 'b'"):
        kinds.resolve({"type": "bb"})


def test_unknown_key_messages_have_one_home():
    """The hand validators' own 'unknown key' messages are gone: the
    schema's is the only one left in the package."""
    from pathlib import Path

    src = Path(ld.__file__).resolve().parent
    hits = [p.relative_to(src).as_posix() for p in src.rglob("*.py")
            if '"unknown key' in p.read_text() or "f\"unknown key" in p.read_text()
            or "unknown table or key" in p.read_text()]
    assert hits == ["schema.py"], hits


def test_a_plant_table_is_checked_once_and_builds_the_plant_python_would(monkeypatch):
    """config resolves [plant] by the plant's schema; the plant takes that
    resolution as it is (not checked again) and has the options the Python
    path, make_plant(type, robot, **options), gives."""
    from lindelta.config import Experiment, build
    from lindelta.plants import PLANTS, make_plant

    for over in ({"plant": {"type": "rigid-rod", "viscous": [1.0, 2.0, 3.0]}},
                 {"plant": {"type": "mujoco", "coulomb": 0.5, "physics_dt": 5e-4}}):
        exp = Experiment.from_dict({**BASE, **over, "controller": {"type": "pid", "kp": 2500,
                                                                   "ki": 200, "kd": 350}})
        table = dict(exp.resolved["plant"])
        cls = PLANTS[table.pop("type")]
        python_way = make_plant(cls.name, exp.robot, **table).options
        with monkeypatch.context() as m:
            def refuse(*a, **k):
                raise AssertionError("the plant's options were resolved a second time")
            m.setattr(type(cls.schema), "resolve", refuse)
            plant = build(exp)[0]
        assert type(plant) is cls
        assert plant.options.keys() == python_way.keys()
        for k, v in python_way.items():
            assert type(plant.options[k]) is type(v) and np.array_equal(
                np.asarray(plant.options[k], dtype=object), np.asarray(v, dtype=object)), k
