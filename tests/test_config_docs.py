"""docs/configuration.md lists the keys the schemas give: its key tables are
generated (python -m lindelta.schema_docs) and this test fails when they
differ, printing the command that regenerates them."""

from __future__ import annotations

from pathlib import Path

from lindelta import schema_docs

DOC = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"


def test_the_reference_is_what_the_schemas_give():
    """In a fresh process: the reference lists what lindelta ships, and a
    plug-in that another test registered in this one is not part of it."""
    import subprocess
    import sys

    text = DOC.read_text(encoding="utf-8")
    assert not schema_docs.missing(text), \
        f"docs/configuration.md has no block for {schema_docs.missing(text)}"
    r = subprocess.run([sys.executable, "-m", "lindelta.schema_docs", "--check", str(DOC)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, \
        (f"docs/configuration.md differs from the schemas; regenerate it: "
         f"{schema_docs.COMMAND}\n{r.stdout}{r.stderr}")


def test_a_stale_reference_is_found_and_rewritten(tmp_path):
    """A row edited by hand (or a key the file lacks) is a difference; the
    generator puts back the schema's row and leaves the prose alone."""
    text = DOC.read_text(encoding="utf-8")
    row = next(ln for ln in text.splitlines() if ln.startswith("| `kp` |"))
    stale = text.replace(row + "\n", "", 1)
    assert stale != text
    p = tmp_path / "configuration.md"
    p.write_text(stale, encoding="utf-8")
    assert schema_docs.main([str(p), "--check"]) == 1
    assert schema_docs.main([str(p)]) == 0
    assert p.read_text(encoding="utf-8") == text
    assert schema_docs.main([str(p), "--check"]) == 0


def test_every_controller_trajectory_and_plant_is_listed_once():
    """The old reference had two contradictory [controller] type rows, neither
    listing all nine controllers."""
    from lindelta import controllers, plants, trajectories

    text = DOC.read_text(encoding="utf-8")
    for table, reg in (("controller", controllers.BUILTIN), ("trajectory", trajectories.BUILTIN),
                       ("plant", plants.BUILTIN)):
        sec = text.split(f"\n### [{table}]\n")[1].split("\n### ")[0]
        rows = [ln for ln in sec.splitlines() if ln.startswith("| `type` |")]
        assert len(rows) == 1, (table, rows)
        for name in reg:
            assert f"'{name}'" in rows[0], (table, name)
            assert f'With type = "{name}"' in sec, (table, name)
