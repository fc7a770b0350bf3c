"""The adaptive controller's claims with their conditions (issue 18, item 10).

docs/identification.md section 5 quotes the numbers this file measures;
``python tests/test_identification_adaptive.py`` prints them:

* MuJoCo, the paper's helix from the paper's start (25 mm off), 10 s, a
  payload the controller does not know, ``adapt = "payload"``: largest 3-D
  error after 2 s and the payload estimate at the end,
* on a plant without rail friction, with rail friction given to the
  controller exactly, and with that friction unknown to it (the friction of
  the identification example: 2.0/2.5/1.8 N s/m, 0.3/0.4/0.5 N).

The sub-micrometre tracking holds only without rail friction: the
payload-only law has no friction term to adapt, so unknown friction goes
into the payload estimate, and even friction given exactly leaves tens of
micrometres (the law's Coulomb term is tanh(v / 5 mm/s), MuJoCo's is a
friction loss).
"""

import functools

import numpy as np
import pytest

import lindelta as ld
from lindelta.controllers import AdaptiveComputedTorque

PAPER = ld.RobotParams.paper()
VISC, COUL = [2.0, 2.5, 1.8], [0.3, 0.4, 0.5]
PAYLOADS = (0.25, 0.5, 1.0)
CONDITIONS = ("no rail friction", "friction given exactly", "friction unknown")


@functools.lru_cache(maxsize=None)
def measure(payload: float, condition: str):
    """(largest 3-D error after 2 s (m), relative error of the m_P estimate)."""
    true = PAPER.replace(m_load=payload)
    kw = {} if condition == "no rail friction" else dict(viscous=VISC, coulomb=COUL)
    given = VISC + COUL if condition == "friction given exactly" else None
    ada = AdaptiveComputedTorque(PAPER, adapt="payload", friction=given)
    res = ld.simulate(ld.plants.make_plant("mujoco", true, **kw), ada, ld.Helix.paper(),
                      duration=10.0, start="paper")
    e = np.linalg.norm(res.task_error, axis=1)
    mP = true.m_p + true.m_load
    return float(e[res.t >= 2.0].max()), float(ada.estimates["m_P"] / mP - 1.0)


@pytest.mark.parametrize("payload", PAYLOADS)
def test_claims_hold_only_in_their_conditions(payload):
    err0, p0 = measure(payload, "no rail friction")
    err1, p1 = measure(payload, "friction given exactly")
    err2, p2 = measure(payload, "friction unknown")
    assert err0 < 1e-6 and abs(p0) < 1e-3                 # sub-micrometre, payload found
    assert 20e-6 < err1 < 100e-6 and abs(p1) < 0.01       # tens of micrometres
    assert 100e-6 < err2 < 500e-6                         # hundreds of micrometres, and
    assert -0.15 < p2 < -0.02                             # the payload several % low
    assert err1 > 50 * err0 and err2 > 3 * err1


@functools.lru_cache(maxsize=None)
def measure_all():
    """adapt = "all": (relative errors of the nine estimates after 60 s of the
    stored excitation on the rigid-rod plant, masses 10-15 % off, friction
    unknown, sensor noise; and on MuJoCo's helix with friction unknown: the
    largest error after 2 s (m) and the m_P estimate's relative error)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from identification_common import excitation
    from lindelta import regressor as R

    true = PAPER.replace(m_load=0.5, m_p=PAPER.m_p * 1.1, m_s=PAPER.m_s * 0.9,
                         m_l=PAPER.m_l * 1.15)
    truth = R.physical_parameters(true, "exact", np.r_[VISC, COUL])
    tr = excitation("paper")
    ada = AdaptiveComputedTorque(PAPER, adapt="all")
    sensor = ld.SensorModel(position_noise=1e-5, velocity_noise=1e-3, quantization=1e-6, seed=3)
    ld.simulate(ld.plants.make_plant("rigid-rod", true, viscous=VISC, coulomb=COUL), ada, tr,
                duration=60.0, start=list(tr.start), sensor=sensor)
    rel = ada.state[:9] / truth - 1.0
    true2 = PAPER.replace(m_load=0.5)
    ada2 = AdaptiveComputedTorque(PAPER, adapt="all")
    res = ld.simulate(ld.plants.make_plant("mujoco", true2, viscous=VISC, coulomb=COUL), ada2,
                      ld.Helix.paper(), duration=10.0, start="paper")
    e = np.linalg.norm(res.task_error, axis=1)
    return rel, float(e[res.t >= 2.0].max()), float(ada2.estimates["m_P"] / (true2.m_p + 0.5) - 1)


def test_all_parameters_on_an_excitation_and_on_the_helix():
    """Within 5 % on the excitation; on the helix (which does not excite
    every parameter) the tracking is good but m_P is not found."""
    rel, err, p = measure_all()
    assert np.abs(rel).max() < 0.05, rel
    assert err < 100e-6 and p > 0.05


def test_docs_quote_these_numbers():
    """docs/identification.md section 5 holds the table this file prints
    (numbers within 5 %, so a platform's last digits do not matter)."""
    import re
    from pathlib import Path

    doc = (Path(__file__).parents[1] / "docs" / "identification.md").read_text()
    nums = lambda text: [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", text)]
    for line in table().splitlines()[2:]:
        head = line.split("|")[1]
        row = [ln for ln in doc.splitlines() if ln.startswith("|" + head + "|")]
        assert row, f"docs/identification.md has no row for {head.strip()}: rerun this file"
        assert np.allclose(nums(row[0]), nums(line), rtol=0.05, atol=1e-3), (row[0], line)
    rel, err, p = measure_all()
    text = all_text(rel, err, p)
    assert " ".join(text.split()) in " ".join(doc.split()), text


def all_text(rel, err, p) -> str:
    return (f"every estimate within {100 * np.abs(rel).max():.2g} % of the truth after 60 s "
            f"(masses {100 * np.abs(rel[:3]).max():.2g} %, friction "
            f"{100 * np.abs(rel[3:]).max():.2g} %)")


def table() -> str:
    rows = ["| payload | " + " | ".join(CONDITIONS) + " |", "|---:|---:|---:|---:|"]
    for m in PAYLOADS:
        cells = []
        for c in CONDITIONS:
            err, p = measure(m, c)
            cells.append(f"{err * 1e6:.3g} um, m_P {100 * p:+.2g} %")
        rows.append(f"| {m:g} kg | " + " | ".join(cells) + " |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(table())
    rel, err, p = measure_all()
    print(all_text(rel, err, p))
    print(f"helix, all nine adapting, friction unknown: {err * 1e6:.3g} um, m_P {100 * p:+.2g} %")
