"""``cycle --verify`` checks every payload, not only the heaviest, and a
payload outside the documented tolerance (peak force <= 1.02 of the limit,
tracking <= 0.1 mm on MuJoCo under CTC) makes the result say so (issue 18,
item 13): the light payloads of the shipped example exceeded the force limit
by 3.3 % and 2.95 % with 0.27 mm tracking, unreported."""

from __future__ import annotations

import json
from pathlib import Path

from lindelta.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_verify_checks_each_payload_and_reports_a_miss(tmp_path, capsys):
    text = (ROOT / "examples" / "pick_and_place.toml").read_text()
    old = "payloads = [0.0, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0]"
    assert old in text
    cfg = tmp_path / "c.toml"
    cfg.write_text(text.replace(old, "payloads = [0.0, 5.0]"))
    out = tmp_path / "out"
    code = main(["cycle", str(cfg), "--out", str(out), "--verify"])
    cap = capsys.readouterr()
    doc = json.loads((out / "cycle.json").read_text())
    chk = doc["mujoco_check"]
    assert [v["payload_kg"] for v in chk["payloads"]] == [0.0, 5.0]
    light, heavy = chk["payloads"]
    # measured: 0 kg 1.0329 of the limit and 0.282 mm; 5 kg 1.0027 and 0.026 mm
    assert light["peak_force_over_limit"] > 1.02 and light["max_error_m"] > 1e-4
    assert not light["ok"]
    assert heavy["peak_force_over_limit"] <= 1.02 and heavy["max_error_m"] <= 1e-4
    assert heavy["ok"]
    assert chk["ok"] is False and doc["complete"] is False
    assert "0 kg: 1.03" in doc["incomplete_reason"] and "1 of 2 payloads" in chk["message"]
    assert code == 1
    assert "payload 0 kg: peak force" in cap.out and "(outside the tolerance)" in cap.out
    assert cap.err.startswith("lindelta: warning: the MuJoCo check is outside its tolerance")
