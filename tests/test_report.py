"""`make report` runs end to end on configs/quick.yaml."""
import os
import subprocess
from pathlib import Path

from test_markdown import assert_tables_well_formed

ROOT = Path(__file__).resolve().parents[1]


def test_make_report_on_quick_config(tmp_path):
    out = tmp_path / "reproduction.md"
    res = subprocess.run(["make", "-s", "report", "REPORT_CONFIG=configs/quick.yaml", f"REPORT={out}"],
                         cwd=ROOT, capture_output=True, text=True, env={**os.environ, "MAKEFLAGS": ""})
    assert res.returncode == 0, res.stdout + res.stderr
    text = out.read_text()
    assert assert_tables_well_formed(text, str(out)) >= 4
    assert text.startswith("<!-- suspsweep: {")
    for heading in ("## Claims and numbers", "## Figures", "## Sensitivity to what the paper does not state"):
        assert heading in text
    assert "| Type 2 comfort-optimal `zc_iso_rms` vs standard | about -25% |" in text
    for fig in ("carpet_type1.png", "fronts.png", "freqresp.png"):
        assert (tmp_path / "figures" / fig).stat().st_size > 15_000
        assert f"figures/{fig}" in text
