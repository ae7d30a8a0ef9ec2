"""The self-contained HTML report, built from saved stage manifests only.

Every figure is embedded as a base64 PNG and the page carries its own CSS, so the single file
opens offline. The report never trains or simulates: it reads what the stages wrote.

Manifest layout (written by each stage of :mod:`myocollab.experiments.demo`)::

    {"tables":  [{"id": "Table 2", "title": str, "columns": [str], "rows": [[cell]], "note": str}],
     "figures": [{"id": "Figure 9", "title": str, "path": "<path relative to the run dir>"}],
     "headline": {name: value}, ...}
"""

from __future__ import annotations

import base64
import html
import platform
import re
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from jinja2 import Environment, select_autoescape

from myocollab.atomic import write_text_atomic

_PACKAGES = ("myocollab", "numpy", "scipy", "torch", "mujoco", "gymnasium", "stable_baselines3",
             "scikit-learn", "pylsl", "myo-sim", "h5py", "matplotlib")

_TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>{{ title }}</title>
<style>
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #345;padding-bottom:.2em}h2{margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.8em 0;font-size:.92em}td,th{border:1px solid #bbb;padding:.25em .6em;text-align:right}
th{background:#eef2f6}td:first-child,th:first-child{text-align:left}caption{font-weight:600;text-align:left;padding:.3em 0}
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#444}
.note{font-size:.88em;color:#555}.kv td{text-align:left}.headline{background:#f6f8fa;padding:.6em 1em;border-left:4px solid #345}
code{background:#f3f3f3;padding:0 .2em}
</style></head><body>
<h1>{{ title }}</h1>
<p class="note">Generated {{ generated }} by <code>{{ command }}</code>. Every number below comes from this run;
the paper's published values stand beside ours where the paper has them. The participants, operator and robot are
simulated (see the documentation of each stage), so agreement or disagreement with the paper is about the method in
our simulated world, not a replication on people.</p>
{% if headline %}<div class="headline"><b>Headline numbers</b><ul>
{% for k, v in headline %}<li>{{ k }}: <b>{{ v }}</b></li>{% endfor %}</ul></div>{% endif %}
{% for s in sections %}
<h2>{{ loop.index }}. {{ s.title }}</h2>
{% if s.text %}<p>{{ s.text }}</p>{% endif %}
{% for t in s.tables %}
<table><caption>{{ t.id }}. {{ t.title }}</caption>
<tr>{% for c in t.columns %}<th>{{ c }}</th>{% endfor %}</tr>
{% for r in t.rows %}<tr>{% for cell in r %}<td>{{ cell }}</td>{% endfor %}</tr>{% endfor %}
</table>{% if t.note %}<p class="note">{{ t.note }}</p>{% endif %}
{% endfor %}
{% for f in s.figures %}
<figure>{% if f.data %}<img alt="{{ f.id }}" src="data:image/png;base64,{{ f.data }}">{% else %}<p class="note">(figure file missing: {{ f.path }})</p>{% endif %}
<figcaption><b>{{ f.id }}.</b> {{ f.title }}</figcaption></figure>
{% endfor %}
{% endfor %}
<h2>Configuration and seeds</h2>
<table class="kv">{% for k, v in config %}<tr><td>{{ k }}</td><td><code>{{ v }}</code></td></tr>{% endfor %}</table>
<h2>Run time</h2>
<table><tr><th>Part</th><th>Seconds</th><th>From cache</th></tr>
{% for r in timings %}<tr><td>{{ r[0] }}</td><td>{{ r[1] }}</td><td>{{ r[2] }}</td></tr>{% endfor %}</table>
<h2>Software</h2>
<table class="kv">{% for k, v in versions %}<tr><td>{{ k }}</td><td>{{ v }}</td></tr>{% endfor %}</table>
</body></html>
"""


def software_versions() -> dict[str, str]:
    """Versions of Python, the platform and the packages the results depend on."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _fmt(cell: Any) -> str:
    if isinstance(cell, float):
        return f"{cell:.4g}"
    return str(cell)


def _natural_key(fig_id: str) -> tuple[Any, ...]:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", fig_id))


def build_report(
    run_dir: Path,
    sections: Sequence[Mapping[str, Any]],
    *,
    title: str,
    command: str,
    config: Mapping[str, Any],
    timings: Sequence[tuple[str, float, bool]],
    headline: Mapping[str, Any] | None = None,
    out_name: str = "report.html",
) -> Path:
    """Write ``run_dir/out_name`` and return its path.

    Parameters
    ----------
    run_dir : Path
        Folder that figure paths in the manifests are relative to.
    sections : sequence of mapping
        ``{"title": str, "text": str, "tables": [...], "figures": [...]}`` in display order
        (tables and figures as in the module docstring).
    title, command : str
        Page title and the command that produced the run.
    config : mapping
        Configuration and seeds, flattened to ``key -> value``.
    timings : sequence of (part of the run, seconds, from cache)
    headline : mapping, optional
        Headline numbers shown at the top.
    """
    rendered_sections = []
    for sec in sections:
        tables = []
        for t in sec.get("tables", []):
            tables.append({"id": t.get("id", ""), "title": t.get("title", ""), "note": t.get("note", ""),
                           "columns": [str(c) for c in t.get("columns", [])],
                           "rows": [[_fmt(c) for c in row] for row in t.get("rows", [])]})
        figures = []
        for f in sorted(sec.get("figures", []), key=lambda f: _natural_key(str(f.get("id", "")))):
            path = run_dir / str(f.get("path", ""))
            data = base64.b64encode(path.read_bytes()).decode() if path.is_file() else ""
            figures.append({"id": f.get("id", ""), "title": f.get("title", ""), "path": str(f.get("path")),
                            "data": data})
        rendered_sections.append({"title": sec.get("title", ""), "text": sec.get("text", ""),
                                  "tables": tables, "figures": figures})
    env = Environment(autoescape=select_autoescape(default=True, default_for_string=True))
    page = env.from_string(_TEMPLATE).render(
        title=title,
        generated=datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        command=command,
        headline=[(k, _fmt(v)) for k, v in (headline or {}).items()],
        sections=rendered_sections,
        config=[(k, html.escape(str(v), quote=False)) for k, v in config.items()],
        timings=[(name, f"{sec:.1f}", "yes" if cached else "no") for name, sec, cached in timings],
        versions=list(software_versions().items()),
    )
    return write_text_atomic(run_dir / out_name, page)
