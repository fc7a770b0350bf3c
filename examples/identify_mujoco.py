"""End to end: identify a MuJoCo robot whose masses and friction are not the
paper's, then control it with computed torque on the identified model.

    .venv/bin/python examples/identify_mujoco.py [OUT_DIR]

1. The "true" robot: Table I with the platform 15 % heavier, the sliders
   15 % lighter, the rods 20 % heavier, a 0.3 kg payload, and rail friction
   (viscous 2.0/2.5/1.8 N s/m, Coulomb 0.3/0.4/0.5 N), simulated in MuJoCo.
2. An exciting trajectory designed on the *nominal* robot (what the user
   knows), played for 4 periods under the paper's CTC (w = 0.5, Table I
   masses); the log is the encoder positions quantised to 1 um and the
   commanded forces with 1 % noise (std 1 % of the peak force).
3. ``lindelta identify`` on that log (exact model), then CTC on the paper's
   helix with the identified model, the true model and the paper's w = 0.5
   model.

Writes into OUT_DIR (default ``identify_example``): ``log.csv``, the
excitation files, the identification outputs, and ``summary.json``.
"""

import json
import sys
from pathlib import Path

import numpy as np

import lindelta as ld
from lindelta.identification import estimation as S
from lindelta.identification import excitation as E
from lindelta import regressor as R

out = Path(sys.argv[1] if len(sys.argv) > 1 else "identify_example")
out.mkdir(parents=True, exist_ok=True)

nominal = ld.RobotParams.paper()
true = nominal.replace(m_p=nominal.m_p * 1.15, m_s=nominal.m_s * 0.85, m_l=nominal.m_l * 1.2,
                       m_load=0.3)
visc, coul = np.array([2.0, 2.5, 1.8]), np.array([0.3, 0.4, 0.5])

# 1-2: excitation, run, log
design = E.design(nominal, E.Limits(v_max=0.5, f_max=50.0), harmonics=5, period=5.0, starts=2)
traj = design.trajectory
plant = ld.plants.make_plant("mujoco", true, viscous=visc.tolist(), coulomb=coul.tolist())
paper_ctc = ld.ComputedTorque(ld.MassSplitModel(nominal, 0.5), kp=1500, kv=200)
run = ld.simulate(plant, paper_ctc, traj, duration=4 * traj.period, control_rate=1000,
                  start=list(traj.start), sensor=ld.SensorModel(quantization=1e-6, seed=1))
rng = np.random.default_rng(7)
q_log = np.round(run.q / 1e-6) * 1e-6                      # the encoder's 1 um steps
f_log = run.f + 0.01 * np.abs(run.f).max() * rng.normal(size=run.f.shape)
S.write_log(out / "log.csv", run.t, q_log, f_log, comment="examples/identify_mujoco.py")

# 3: identify (what `lindelta identify log.csv --out DIR --robot ROBOT.toml` does)
ident = S.identify(S.read_log(out / "log.csv"), nominal, "exact")
lumped = S.identify(S.read_log(out / "log.csv"), nominal, "lumped")
(out / "identified_robot.toml").write_text(S.robot_toml(ident))
(out / "report.md").write_text(S.report_markdown(ident))
S.plot_forces(ident, out / "forces.png")
truth = R.physical_parameters(true, "exact", np.r_[visc, coul])
rows = []
print(f"excitation condition number {design.cond:.4g}; paper's helix "
      f"{E.excitation_condition(nominal, ld.Helix.paper(), 10.0):.4g}")
print(f"{'parameter':10s} {'identified':>11s} {'+- se':>9s} {'true':>9s} {'error':>8s}")
for n, v, s, tv in zip(ident.names, ident.theta, ident.se, truth):
    rows.append({"name": n, "identified": v, "se": s, "true": tv, "error_pct": 100 * (v - tv) / tv})
    print(f"{n:10s} {v:11.5f} {s:9.2g} {tv:9.5f} {100 * (v - tv) / tv:7.2f} %")
print(f"held-out force RMSE {100 * ident.rmse_relative:.3g} % of the peak force, "
      f"{100 * ident.rmse_away_relative:.3g} % away from slider reversals")
within = np.abs(ident.theta - truth) / ident.se
print(f"errors in standard errors (Newey-West): {', '.join(f'{z:.2g}' for z in within)}")
total = 3 * true.m_s + true.m_p + true.m_load + 6 * true.m_l
lx = lumped.extra
print(f"lumped model: 3 m_s_bar + m_p_bar = {lx['lumped_mass_sum_kg']:.4f} kg against the true "
      f"total 3 m_s + m_P + 6 m_l = {total:.4f} kg ({100 * (lx['lumped_mass_sum_kg'] / total - 1):+.1f} "
      f"%); w_s = {lx['w_s']:.3f}, w_p = {lx['w_p']:.3f}; friction errors "
      f"{', '.join(f'{100 * (v / tv - 1):+.1f}' for v, tv in zip(lumped.theta[2:], truth[3:]))} %")

# 4: CTC on the paper's helix with each model
models = {
    "identified (exact)": ld.RigidRodModel(ident.robot),
    "true (exact)": ld.RigidRodModel(true),
    "paper (w = 0.5, Table I)": ld.MassSplitModel(nominal, 0.5),
    "w = 0.5, true masses": ld.MassSplitModel(true, 0.5),
}
ctc_rmse = {}
for start in ("reference", "paper"):
    for name, model in models.items():
        plant = ld.plants.make_plant("mujoco", true, viscous=visc.tolist(), coulomb=coul.tolist())
        res = ld.simulate(plant, ld.ComputedTorque(model, kp=1500, kv=200), ld.Helix.paper(),
                          duration=10.0, control_rate=1000, start=start)
        e = res.task_error
        ctc_rmse[f"{start}: {name}"] = float(np.sqrt((e ** 2).sum(axis=1).mean()))
print("CTC on the paper's helix, MuJoCo true robot, 3-D position RMSE:")
for k, v in ctc_rmse.items():
    print(f"  start {k:40s} {v * 1e3:.4f} mm")
(out / "summary.json").write_text(json.dumps({
    "condition_number": design.cond, "parameters": rows,
    "holdout_rmse_relative": ident.rmse_relative,
    "holdout_rmse_away_from_reversals_relative": ident.rmse_away_relative,
    "lumped_mass_sum_kg": lx["lumped_mass_sum_kg"], "true_total_moving_mass_kg": total,
    "ctc_rmse_m": ctc_rmse}, indent=2))
