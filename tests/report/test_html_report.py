"""The HTML report is one self-contained file built from manifests."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from myocollab.report.html import build_report


def test_report_embeds_tables_and_figures(tmp_path: Path) -> None:
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    (tmp_path / "s").mkdir()
    fig.savefig(tmp_path / "s" / "f.png")
    plt.close(fig)
    sections = [{
        "title": "Force estimation",
        "tables": [{"id": "Table 2", "title": "Ablation", "columns": ["Method", "Mean error"],
                    "rows": [["AGA-TGNN", 1.23456], ["<script>", 2.0]]}],
        "figures": [{"id": "Figure 9", "title": "Ablation curves", "path": "s/f.png"},
                    {"id": "Figure 10", "title": "missing", "path": "s/nope.png"}],
    }]
    out = build_report(tmp_path, sections, title="T", command="myocollab demo", config={"seed": 0},
                       timings=[("Force", 1.5, False)], headline={"AGA-TGNN mean error (N)": 1.2345})
    page = out.read_text()
    assert "Table 2. Ablation" in page and "1.235" in page
    assert "data:image/png;base64," in page
    assert "&lt;script&gt;" in page and "<script>" not in page
    assert "figure file missing" in page
    assert page.index("Figure 9") < page.index("Figure 10")
    assert "torch" in page  # software versions
    assert not list(tmp_path.glob(".report.*"))
