"""Property tests: random and hostile input to the config loader and the
kinematics either works or raises lindelta's own error, never anything else."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from lindelta import RobotParams, kinematics
from lindelta.config import SCHEMA, Experiment, load_experiment
from lindelta.errors import LindeltaError

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])

# --------------------------------------------------------------------------- #
# hostile values: everything TOML can hold, and more (dicts may hold anything)
floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [0.0, -0.0, 1e-300, -1e300, 1e308, math.nan, math.inf, -math.inf, 0.5, 1500.0, 1e-3])
ints = st.integers(min_value=-(2 ** 70), max_value=2 ** 70) | st.sampled_from(
    [0, 1, -1, 3, 10 ** 400, -10 ** 400])
scalars = (floats | ints | st.booleans() | st.text(max_size=8) | st.none()
           | st.sampled_from(["ctc", "pid", "helix", "hold", "mujoco", "rigid-rod",
                              "mass-split", "paper", "reference"]))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=5), inner, max_size=3), max_leaves=12)

KNOWN_KEYS = sorted({k for spec in SCHEMA.values() for k in spec["common"]}
                    | {k for spec in SCHEMA.values() for kt in spec.get("by_type", {}).values()
                       for k in kt})
keys = st.sampled_from(KNOWN_KEYS) | st.text(max_size=6)
tables = st.dictionaries(keys, values, max_size=6)
configs = st.dictionaries(
    st.sampled_from(list(SCHEMA) + ["description", "extra"]) | st.text(max_size=5),
    tables | values, max_size=7)


def _valid_base():
    return {"controller": {"type": "ctc", "kp": 1500.0, "kv": 200.0},
            "plant": {"type": "rigid-rod"}, "simulation": {"duration": 0.05}}


@SETTINGS
@given(configs)
def test_random_configs_work_or_raise_lindelta_errors(d):
    try:
        Experiment.from_dict(d, source="hyp")
    except LindeltaError as exc:
        assert str(exc).startswith("hyp"), exc


@SETTINGS
@given(st.sampled_from(list(SCHEMA)), keys, values)
def test_one_hostile_value_in_a_valid_config(table, key, value):
    """A valid config with one key replaced: it loads, or the error names the key."""
    d = _valid_base()
    d.setdefault(table, {})[key] = value
    try:
        ex = Experiment.from_dict(d, source="hyp")
    except LindeltaError as exc:
        msg = str(exc)
        assert msg.startswith("hyp") and "\n" not in msg
        assert f"[{table}]" in msg or "[trajectory]" in msg or "[simulation]" in msg, msg
    else:
        r = ex.resolved
        assert Experiment.from_dict(r, source="again").resolved == r


@SETTINGS
@given(st.sampled_from(KNOWN_KEYS), values, values)
def test_overrides_work_or_raise_lindelta_errors(key, v1, v2):
    ex = Experiment.from_dict(_valid_base())
    for table in SCHEMA:
        try:
            ex.with_overrides({f"{table}.{key}": v1, f"controller.{key}": v2})
        except LindeltaError:
            pass


HOSTILE = [math.nan, math.inf, -math.inf, 10 ** 400, -10 ** 400, 2 ** 63, 1e308, -1e-308, 0, -1,
           0.5, True, "", "x" * 300, None, [], [math.nan] * 3, [1, 2], [[1, 2, 3]] * 3,
           [[1, 0, 0], [0, 1, 0], [0, 0, math.inf]], {"a": 1}, [{"b": 2}], [10 ** 400] * 3]
ALL_KEYS = sorted({(t, k) for t, spec in SCHEMA.items()
                   for k in list(spec["common"]) + [k for kt in spec.get("by_type", {}).values()
                                                    for k in kt]})


@pytest.mark.parametrize("table, key", ALL_KEYS)
def test_every_key_with_every_hostile_value(table, key):
    """Each schema key, in turn, set to each hostile value in a valid config."""
    for value in HOSTILE:
        d = _valid_base()
        d.setdefault(table, {})[key] = value
        if table == "trajectory" and key != "type":
            d["trajectory"]["type"] = "hold" if key == "point" else "helix"
        try:
            Experiment.from_dict(d, source="hyp")
        except LindeltaError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("hyp"), exc


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") \
            if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError


toml_scalars = (st.floats(allow_nan=True, allow_infinity=True) | st.integers(-2 ** 63, 2 ** 63 - 1)
                | st.booleans() | st.text(alphabet=st.characters(min_codepoint=32,
                                                                 max_codepoint=126), max_size=8))
toml_values = st.recursive(toml_scalars, lambda inner: st.lists(inner, max_size=3), max_leaves=6)


@SETTINGS
@given(st.dictionaries(st.sampled_from(list(SCHEMA)),
                       st.dictionaries(st.sampled_from(KNOWN_KEYS), toml_values, max_size=4),
                       max_size=4))
def test_random_toml_files(tmp_path_factory, doc):
    lines = []
    for table, kv in doc.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in kv.items()]
    text = "\n".join(lines) + "\n"
    p = tmp_path_factory.mktemp("toml") / "x.toml"
    p.write_text(text)
    try:
        load_experiment(p)
    except LindeltaError as exc:
        assert str(exc).startswith(str(p)) and "\n" not in str(exc)


@SETTINGS
@given(st.binary(max_size=200) | st.text(max_size=200).map(lambda s: s.encode("utf-8",
                                                                          "surrogatepass")))
def test_random_bytes_are_not_toml(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("bytes") / "x.toml"
    p.write_bytes(data)
    try:
        load_experiment(p)
    except LindeltaError:
        pass


# --------------------------------------------------------------------------- #
ROBOT = RobotParams.paper()
elem = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.sampled_from(
    [0.0, 0.05, -0.05, 0.3411, 0.5, 0.8521, 1e300, -1e300, math.nan, math.inf])
shapes = st.sampled_from([(), (1,), (2,), (3,), (4,), (0, 3), (1, 3), (5, 3), (3, 3), (2, 2),
                          (3, 1), (2, 3, 3), (0,)])


@st.composite
def arrays(draw):
    shape = draw(shapes)
    n = int(np.prod(shape)) if shape else 1
    vals = draw(st.lists(elem, min_size=n, max_size=n))
    return np.array(vals, dtype=float).reshape(shape)


@st.composite
def workspace_points(draw):
    """Points in or near the workspace, to exercise the successful paths too."""
    n = draw(st.integers(1, 4))
    xy = draw(st.lists(st.floats(-0.2, 0.2), min_size=2 * n, max_size=2 * n))
    z = draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    return np.column_stack([np.reshape(xy, (n, 2)), z])


def _check_output(out, arg):
    out = np.asarray(out)
    assert out.shape[-1] == 3 and out.shape[0] == (arg.shape[0] if arg.ndim == 2 else 3) \
        or out.shape in ((3,), (3, 3))


@SETTINGS
@given(arrays() | workspace_points())
def test_kinematics_work_or_raise_lindelta_errors(p):
    for fn in (kinematics.inverse, kinematics.jacobian, kinematics.forward,
               kinematics.in_workspace):
        try:
            out = fn(ROBOT, p)
        except LindeltaError:
            continue
        if fn is not kinematics.in_workspace:
            assert np.isfinite(out).all(), (fn.__name__, p, out)
    try:
        kinematics.accel_bias(ROBOT, p, p)
    except LindeltaError:
        pass


@SETTINGS
@given(workspace_points())
def test_forward_inverts_inverse_where_it_works(p):
    try:
        q = kinematics.inverse(ROBOT, p)
    except LindeltaError:
        return
    np.testing.assert_allclose(kinematics.forward(ROBOT, q), p, atol=1e-9)


@SETTINGS
@given(arrays())
def test_check_point_never_crashes(p):
    try:
        chk = kinematics.check_point(ROBOT, p)
    except LindeltaError:
        return
    assert isinstance(chk.ok, bool) and (chk.ok or chk.reason)


@SETTINGS
@given(st.dictionaries(st.sampled_from(RobotParams.field_names()), values, max_size=4))
def test_robot_params_work_or_raise_lindelta_errors(kw):
    try:
        RobotParams(**kw)
    except LindeltaError:
        pass


@pytest.mark.parametrize("bad", ["abc", [1, "x", 3], {"a": 1}, object()])
def test_kinematics_non_numeric_input(bad):
    for fn in (kinematics.inverse, kinematics.forward, kinematics.jacobian):
        with pytest.raises(LindeltaError):
            fn(ROBOT, bad)
