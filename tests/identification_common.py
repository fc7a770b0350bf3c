"""Shared fixtures of the identification tests: robots, a fixed excitation
(designed once by ``excitation.design`` on Table I and stored, so the tests
do not rerun the optimiser) and simulated logs."""

import functools

import numpy as np

import lindelta as ld
from lindelta.identification import excitation as E

from robots import PRINTER

PAPER = ld.RobotParams.paper()
# "true" robots: up to 20 % off the nominal masses, and a payload
TRUE_PAPER = PAPER.replace(m_p=PAPER.m_p * 1.15, m_s=PAPER.m_s * 0.85, m_l=PAPER.m_l * 1.2,
                           m_load=0.3)
TRUE_PRINTER = PRINTER.replace(m_p=PRINTER.m_p * 0.85, m_s=PRINTER.m_s * 1.1,
                               m_l=PRINTER.m_l * 1.2, m_load=0.05)
VISC = np.array([2.0, 2.5, 1.8])
COUL = np.array([0.3, 0.4, 0.5])


# Excitations designed by `lindelta excite` (paper: default settings, cond 20.1;
# printer: --harmonics 4 --period 4 --v-max 0.4 --f-max 20, cond 23.0, then its
# centre moved from y = 0.0806 to 0.05 m to keep the rods clear of rail 3 for
# the rail-clearance check: cond 27.8), stored
# so that the tests do not rerun the optimiser (tests/test_identification_excitation.py
# tests the optimiser itself).
_STORED = {
    "paper": dict(center=[-0.0095853219648917697, -0.10783018066098594, 0.58281757220018626],
         a=[[0.005515948044442609, 0.019042985694427628, 0.067558204322096541, 0.25288236766182587, -0.34499950572279264],
          [-0.0059800185617900278, -0.0044642553637994848, -0.027793064619819976, 0.015716977162474759, 0.022520361382934732],
          [0.084577972440947446, 0.044890693449304846, 0.091029319396160047, -0.052612169546475761, -0.16788581573993658]],
         b=[[0.0092643083191037423, -0.01736744893110469, -0.038696489399781077, -0.12904678887718393, 0.13154944265023691],
          [0.020078515319154777, 0.013423641638810458, 0.021407434931474047, 0.032254533742606804, -0.048033247672325009],
          [-0.10088742824954697, -0.041692050422540677, -0.069885932730448783, 0.03241278425713006, 0.052855638051490884]],
         period=5.0),
    "printer": dict(center=[-3.6756681874268453e-05, 0.05, 0.3502218304594602],
         a=[[-0.042260851163544499, -0.13682065261327392, -0.279817777241753, 0.45889928101857141],
          [-3.0830963191300428e-05, -8.7406690061400514e-05, -9.6344908564600411e-05, 0.00021458256181730137],
          [9.3041834065478066e-06, 2.4868001657485702e-05, 9.0128452457805849e-06, -4.3185030309814094e-05]],
         b=[[-3.929937563976985e-06, -1.4567857368569186e-05, -1.1929237740575103e-05, 1.7213341380710165e-05],
          [0.039808042976497218, 0.033798899078939786, -0.0031120891357154594, -0.024517393431807602],
          [-0.0034956552504038351, 0.0012409800717764095, 0.00044226675629618954, -7.8276290509388254e-05]],
         period=4.0),
}


def excitation(robot_name: str) -> E.FourierExcitation:
    d = _STORED[robot_name]
    return E.FourierExcitation(**d)


@functools.lru_cache(maxsize=None)
def simulated_run(robot_name: str, plant: str = "rigid-rod", periods: int = 3,
                  friction: bool = True):
    """(SimResult, true robot, friction (6,)) of the excitation played under
    the nominal paper CTC (w = 0.5) on the true robot."""
    nominal = PAPER if robot_name == "paper" else PRINTER
    true = TRUE_PAPER if robot_name == "paper" else TRUE_PRINTER
    visc, coul = (VISC, COUL) if friction else (np.zeros(3), np.zeros(3))
    if robot_name == "printer":
        visc, coul = visc * 0.5, coul * 0.5
    traj = excitation(robot_name)
    pl = ld.plants.make_plant(plant, true, viscous=list(visc), coulomb=list(coul))
    ctc = ld.ComputedTorque(ld.MassSplitModel(nominal, 0.5), kp=1500, kv=200)
    res = ld.simulate(pl, ctc, traj, duration=periods * traj.period, control_rate=1000,
                      start=list(traj.start), sensor=ld.SensorModel(quantization=1e-6, seed=1))
    return res, true, np.r_[visc, coul]


def noisy_log(res, noise=0.01, seed=7):
    """Encoder positions quantised to 1 um, forces with white noise of std
    ``noise`` times the peak force."""
    from lindelta.identification.estimation import Log

    rng = np.random.default_rng(seed)
    q = np.round(res.q / 1e-6) * 1e-6
    f = res.f + noise * np.abs(res.f).max() * rng.normal(size=res.f.shape)
    return Log(res.t.copy(), q, f, "simulated")
