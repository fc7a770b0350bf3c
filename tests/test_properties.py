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


# valid experiments, drawn from what the documentation allows: they must load,
# keep every value they were given and load again from their resolved form
def _pos(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def valid_configs(draw):
    """A valid experiment as a dict (the tables a user writes), on the analytic plant."""
    rate = draw(st.sampled_from([500.0, 1000.0, 2000.0]))
    d = {"simulation": {"control_rate": rate,
                        "duration": draw(st.integers(1, 200)) / rate,
                        "start": draw(st.sampled_from(["paper", "reference"]))},
         "plant": {"type": "rigid-rod",
                   "physics_dt": 1.0 / rate / draw(st.sampled_from([1, 2, 4]))}}
    if draw(st.booleans()):
        d["controller"] = {"type": "ctc", "kp": draw(_pos(10.0, 5000.0)),
                           "kv": draw(_pos(1.0, 500.0))}
        if draw(st.booleans()):
            d["controller"].update(model="mass-split", w=draw(_pos(0.0, 1.0)))
    else:
        d["controller"] = {"type": "pid", "kp": draw(_pos(10.0, 5000.0)),
                           "ki": draw(_pos(0.0, 500.0)), "kd": draw(_pos(1.0, 500.0))}
    if draw(st.booleans()):
        d["trajectory"] = {"type": "helix", "r0": draw(_pos(0.0, 0.05)),
                           "a": draw(_pos(0.0, 4.0)), "b": draw(_pos(0.0, 4.0)),
                           "z0": draw(_pos(0.36, 0.6)), "v": draw(_pos(0.0, 0.02))}
    else:
        d["trajectory"] = {"type": "hold", "point": [draw(_pos(-0.05, 0.05)),
                                                     draw(_pos(-0.05, 0.05)),
                                                     draw(_pos(0.36, 0.8))]}
    if draw(st.booleans()):
        d["robot"] = {"m_load": draw(_pos(0.0, 1.0)), "m_p": draw(_pos(0.05, 1.0))}
    if draw(st.booleans()):
        d["sensor"] = {"position_noise": draw(_pos(0.0, 1e-4)),
                       "seed": draw(st.integers(0, 2 ** 31))}
    return d


def _assert_kept(d, resolved):
    """Every value of the input dict is in the resolved configuration."""
    for table, kv in d.items():
        if not isinstance(kv, dict):
            continue
        for key, v in kv.items():
            got = resolved[table][key]
            if isinstance(v, (list, tuple)):
                np.testing.assert_allclose(got, v, rtol=1e-15, err_msg=f"{table}.{key}")
            elif isinstance(v, float):
                assert got == pytest.approx(v, rel=1e-15, abs=0), (table, key, got, v)
            else:
                assert got == v, (table, key, got, v)


@SETTINGS
@given(valid_configs())
def test_valid_configs_load_keep_their_values_and_reload(d):
    ex = Experiment.from_dict(d, source="hyp")
    r = ex.resolved
    _assert_kept(d, r)
    assert set(r) >= {"robot", "trajectory", "controller", "plant", "simulation", "sensor"}
    assert Experiment.from_dict(r, source="again").resolved == r


@SETTINGS
@given(valid_configs(), st.data())
def test_valid_configs_with_one_hostile_value(d, data):
    """A valid experiment with one value replaced by anything: it loads and keeps the
    new value, or the one-line error names the source and the table."""
    table = data.draw(st.sampled_from(sorted(k for k in d if k != "plant")))
    # printable keys: a key with a control character is echoed as is in the
    # message (a newline breaks the one-line rule; reported, config.py's to fix)
    key = data.draw(st.sampled_from(sorted(d[table])) | st.sampled_from(KNOWN_KEYS)
                    | st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=6))
    d[table][key] = data.draw(values)
    try:
        ex = Experiment.from_dict(d, source="hyp")
    except LindeltaError as exc:
        msg = str(exc)
        assert msg.startswith("hyp") and "\n" not in msg, msg
        assert f"[{table}]" in msg or "[simulation]" in msg or "[trajectory]" in msg, msg
    else:
        assert Experiment.from_dict(ex.resolved, source="again").resolved == ex.resolved


@SETTINGS
@given(configs)
def test_random_configs_work_or_raise_lindelta_errors(d):
    try:
        Experiment.from_dict(d, source="hyp")
    except LindeltaError as exc:
        assert str(exc).startswith("hyp") and "\n" not in str(exc), exc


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


def _flat(d):
    return {f"{t}.{k}": v for t, kv in d.items() for k, v in kv.items()}


@SETTINGS
@given(valid_configs(), valid_configs())
def test_overrides_give_the_same_experiment_as_the_merged_file(base, other):
    """Overriding a valid experiment with the keys of another gives exactly the
    experiment of the merged tables (tables of another type are left out: an
    override changes values, the keys of the old type would stay)."""
    ex = Experiment.from_dict(base, source="base")
    other = {t: kv for t, kv in other.items()
             if "type" not in kv or base.get(t, {}).get("type") == kv["type"]}
    ov = _flat(other)
    merged = {t: dict(kv) for t, kv in base.items()}
    for t, kv in other.items():
        merged.setdefault(t, {}).update(kv)
    try:
        want = Experiment.from_dict(merged, source="merged").resolved
    except LindeltaError:  # e.g. a helix moved out of the workspace by the new robot
        with pytest.raises(LindeltaError):
            ex.with_overrides(ov)
        return
    got = ex.with_overrides(ov).resolved
    assert got == want
    _assert_kept(other, got)


@SETTINGS
@given(valid_configs(), st.sampled_from(KNOWN_KEYS), values)
def test_a_hostile_override_is_kept_or_named(base, key, value):
    ex = Experiment.from_dict(base)
    table = "controller" if key in ("kp", "kv", "ki", "kd", "w", "model") else \
        next((t for t in SCHEMA if key in SCHEMA[t]["common"]), "simulation")
    try:
        got = ex.with_overrides({f"{table}.{key}": value})
    except LindeltaError as exc:
        assert key in str(exc) and "\n" not in str(exc), exc
    else:
        assert Experiment.from_dict(got.resolved).resolved == got.resolved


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


def _toml_text(d) -> str:
    lines = []
    for table, kv in d.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in kv.items()]
    return "\n".join(lines) + "\n"


@SETTINGS
@given(valid_configs())
def test_valid_toml_files_load_to_the_same_experiment(tmp_path_factory, d):
    p = tmp_path_factory.mktemp("toml") / "x.toml"
    p.write_text(_toml_text(d))
    got = load_experiment(p)
    assert got.resolved == Experiment.from_dict(d).resolved
    assert str(p) in got.source


@SETTINGS
@given(st.dictionaries(st.sampled_from(list(SCHEMA)),
                       st.dictionaries(st.sampled_from(KNOWN_KEYS), toml_values, max_size=4),
                       max_size=4))
def test_random_toml_files(tmp_path_factory, doc):
    p = tmp_path_factory.mktemp("toml") / "x.toml"
    p.write_text(_toml_text(doc))
    try:
        ex = load_experiment(p)
    except LindeltaError as exc:
        assert str(exc).startswith(str(p)) and "\n" not in str(exc)
    else:
        _assert_kept(doc, ex.resolved)


@SETTINGS
@given(valid_configs(), st.integers(0, 10 ** 6), st.binary(min_size=1, max_size=3))
def test_corrupted_toml_files_load_or_are_named(tmp_path_factory, d, where, junk):
    """A valid file with a few bytes replaced: it loads (to an experiment that
    reloads the same), or the one-line error starts with the file's name."""
    data = bytearray(_toml_text(d).encode())
    k = where % len(data)
    data[k:k + len(junk)] = junk
    p = tmp_path_factory.mktemp("bytes") / "x.toml"
    p.write_bytes(bytes(data))
    try:
        ex = load_experiment(p)
    except LindeltaError as exc:
        assert str(exc).startswith(str(p)) and "\n" not in str(exc), exc
    else:
        assert Experiment.from_dict(ex.resolved).resolved == ex.resolved


@SETTINGS
@given(st.binary(max_size=200) | st.text(max_size=200).map(lambda s: s.encode("utf-8",
                                                                          "surrogatepass")))
def test_random_bytes_are_not_toml(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("bytes") / "x.toml"
    p.write_bytes(data)
    try:
        ex = load_experiment(p)
    except LindeltaError as exc:
        assert str(exc).startswith(str(p)) and "\n" not in str(exc), exc
    else:  # e.g. an empty file, or one that happens to be a valid experiment
        assert Experiment.from_dict(ex.resolved).resolved == ex.resolved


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


@st.composite
def valid_robots(draw):
    """Geometry and masses that satisfy the documented bounds (a > c + d,
    L > a - c - d, 0 <= z_min < z_max, m_p and m_s > 0, other masses >= 0)."""
    c = draw(_pos(0.0, 0.05))
    d = draw(_pos(0.005, 0.08))
    a = c + d + draw(_pos(0.02, 0.3))
    z_min = draw(_pos(0.0, 0.5))
    return {"a": a, "c": c, "d": d, "L": (a - c - d) * 1.001 + draw(_pos(0.0, 0.5)),
            "z_min": z_min, "z_max": z_min + draw(_pos(0.01, 0.5)),
            "m_p": draw(_pos(0.01, 2.0)), "m_s": draw(_pos(0.01, 2.0)), "m_l": draw(_pos(0.0, 0.5)),
            "m_load": draw(_pos(0.0, 2.0)),
            "gravity": tuple(draw(st.sampled_from([(0, -9.81, 0), (0, 0, -9.81), (0, 0, 9.81),
                                                   (1.0, 2.0, -9.0)]))),
            "tower_angles_deg": tuple(draw(st.sampled_from([(210, 330, 90), (0, 120, 240),
                                                            (90, 210, 330)])))}


@SETTINGS
@given(valid_robots())
def test_valid_robots_are_built_as_given(kw):
    r = RobotParams(**kw)
    for k, v in kw.items():
        np.testing.assert_allclose(getattr(r, k), v, rtol=0, atol=0, err_msg=k)
    assert RobotParams(**r.to_dict()) == r
    assert r.R == pytest.approx(kw["a"] - kw["c"] - kw["d"], rel=1e-15)
    np.testing.assert_allclose(np.linalg.norm(r.e[:, :2], axis=1), 1.0, rtol=1e-15)


@SETTINGS
@given(valid_robots(), st.sampled_from(sorted(RobotParams.field_names())), values)
def test_robot_with_one_hostile_field_is_built_or_names_it(kw, field, value):
    kw[field] = value
    try:
        r = RobotParams(**kw)
    except LindeltaError as exc:
        msg = str(exc)
        assert msg.startswith("RobotParams") and "\n" not in msg, msg
        # the message names the field, or the relation it breaks
        assert field in msg or "a - c - d" in msg or "z_min" in msg, msg
    else:
        assert RobotParams(**r.to_dict()) == r


@pytest.mark.parametrize("bad", ["abc", [1, "x", 3], {"a": 1}, object()])
def test_kinematics_non_numeric_input(bad):
    for fn in (kinematics.inverse, kinematics.forward, kinematics.jacobian):
        with pytest.raises(LindeltaError):
            fn(ROBOT, bad)
