"""The names-and-units page is generated from the code and must be current."""
from pathlib import Path

from suspsweep import nomenclature
from suspsweep.models import PARAMS
from suspsweep.simulate import METRICS

ROOT = Path(__file__).resolve().parents[1]


def test_nomenclature_page_is_current():
    """`make docs` regenerates docs/nomenclature.md; a stale page fails here."""
    assert (ROOT / "docs" / "nomenclature.md").read_text() == nomenclature.markdown()


def test_every_results_column_has_a_unit():
    for col in ("point_id", "model") + tuple(PARAMS) + METRICS:
        assert col in nomenclature.COLUMNS or col in PARAMS, col
    for name, p in PARAMS.items():
        assert p.unit, name
