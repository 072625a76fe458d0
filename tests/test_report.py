"""cosim report: thesis-layout tables from run/sweep folders, findings verdicts, self-contained HTML
(rendered in headless Chromium when it is installed)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mr_cosim.cli import main as cli_main
from mr_cosim.report import collect, write_report

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)

KPI_SPECS = [
    {"name": "KPI1", "kind": "kpi1", "signal": "body.Zdd_s"},
    {"name": "KPI2", "kind": "kpi2", "signal": "body.Zdd_s"},
    {"name": "settling_time", "kind": "settling_time", "signal": "body.Z_s"},
    {"name": "energy_FL", "kind": "energy", "signal": "damper.I_eff"},
    {"name": "energy_FR", "kind": "energy", "signal": "damper.I_eff"},
]


def fake_run(folder: Path, name: str, zeta: float, current_A: float) -> dict[str, float]:
    """A run folder as ``cosim run`` writes it: a damped 1.5 Hz oscillation and its KPIs."""
    from mr_cosim.components.metrics import ride as rm

    t = np.arange(0.0, 3.0 + 5e-4, 1e-3)
    w = 2 * np.pi * 1.5
    z = 0.02 * np.exp(-zeta * w * t) * np.cos(w * t)
    acc = np.gradient(np.gradient(z, t), t)
    cur = np.full_like(t, current_A)
    frame = pd.DataFrame({"time": t, "body.Z_s": z, "body.Zdd_s": acc, "damper.I_eff": cur})
    e = rm.damper_energy_J(t, cur)
    kpis = {
        "KPI1": rm.kpi1(acc),
        "KPI2": rm.kpi2(acc),
        "settling_time": rm.settling_time_s(t, z, final_value=0.0),
        "energy_FL": e,
        "energy_FR": e,
    }
    folder.mkdir(parents=True)
    frame.to_parquet(folder / "results.parquet")
    meta = {
        "complete": True,
        "error": None,
        "scenario_file": f"scenarios/{name}.json",
        "scenario": {"name": name},
        "resolved": {"kpis": KPI_SPECS},
        "fmus": {"body": {"model_name": "SprungBody", "sha256": "ab" * 32}},
        "versions": {"python": "3.x", "numpy": np.__version__},
        "platform": "test",
        "kpis": kpis,
        "wall_time_s": 1.0,
        "simulated_time_s": 3.0,
    }
    (folder / "metadata.json").write_text(json.dumps(meta))
    return kpis


@pytest.fixture()
def sweep_dir(tmp_path: Path) -> tuple[Path, dict[str, dict[str, float]]]:
    out = tmp_path / "sweep"
    labels = {"MRPassive": (0.2, 0.0), "soft ctl": (0.4, 0.5), "firm ctl": (0.7, 1.0)}
    kpis, rows, cases = {}, [], []
    for i, (label, (zeta, cur)) in enumerate(labels.items()):
        cid = f"case_{i:03d}"
        kpis[label] = fake_run(out / "cases" / cid, label, zeta, cur)
        rows.append({"case_id": cid, "label": label, "status": "complete", "error": "", "result_dir": f"cases/{cid}"})
        cases.append(
            {"case_id": cid, "label": label, "thesis": {"settling_time": 2.725} if label == "MRPassive" else {}}
        )
    rows.append(
        {
            "case_id": "case_003",
            "label": "crashed",
            "status": "failed",
            "error": "worker process died",
            "result_dir": "cases/case_003",
        }
    )
    pd.DataFrame(rows).to_parquet(out / "results.parquet")
    findings = [
        {
            "claim": "controllers settle faster",
            "kpi": "settling_time",
            "better": "lower",
            "cases": ["soft ctl", "firm ctl", "NMPC"],
            "than": ["MRPassive"],
        },
        {
            "claim": "the passive damper uses more energy",
            "kpi": "energy",
            "better": "higher",
            "cases": ["MRPassive"],
            "than": ["firm ctl"],
        },
        {
            "claim": "firm control gains more settling time over soft than soft over passive",
            "mode": "gain",
            "kpi": "settling_time",
            "better": "lower",
            "cases": ["firm ctl", "soft ctl"],
            "than": ["soft ctl", "MRPassive"],
        },
        {
            "claim": "gain with a case not run",
            "mode": "gain",
            "kpi": "kpi1",
            "better": "higher",
            "cases": ["NMPC", "MRPassive"],
            "than": ["soft ctl", "MRPassive"],
        },
    ]
    (out / "sweep.json").write_text(json.dumps({"sweep": {"name": "toy study", "findings": findings}, "cases": cases}))
    return out, kpis


def test_tables_follow_the_thesis_layout_and_findings_are_checked(sweep_dir, tmp_path: Path) -> None:
    folder, kpis = sweep_dir
    (group,) = collect([folder])
    assert [c.label for c in group.cases] == ["MRPassive", "soft ctl", "firm ctl", "crashed"]
    # energy = sum over the dampers (two per-corner KPIs), Eq. 8.2 at 12 V: E = 12 * I * 3 s per damper
    assert group.cases[2].kpi_by_kind("energy") == pytest.approx(2 * 12.0 * 1.0 * 3.0, rel=1e-9)
    paths = write_report([folder], tmp_path / "rep", "toy report")
    md = paths["markdown"].read_text()
    st = {k: v["settling_time"] for k, v in kpis.items()}
    # Table 8.3 layout: two (case, settling time) pairs per row, cases in order, split in halves
    assert f"| MRPassive | {st['MRPassive']:.4f} | firm ctl | {st['firm ctl']:.4f} |" in md
    assert f"| soft ctl | {st['soft ctl']:.4f} |  | — |" in md
    assert f"| MRPassive | Settling Time [s] | {st['MRPassive']:.4f} | 2.7250 | {st['MRPassive'] - 2.725:.4f} |" in md
    # more damping settles faster: the first finding agrees on the pairs that exist, says what is missing
    assert "agrees (soft ctl vs MRPassive, firm ctl vs MRPassive); not run: NMPC" in md
    # the passive case has zero current: the second claim is false for our numbers and the report says so
    assert "DISAGREES: MRPassive not better than firm ctl" in md
    # mode gain compares the two differences; 'better' sets the sign (lower settling time: more negative)
    g_firm, g_soft = st["firm ctl"] - st["soft ctl"], st["soft ctl"] - st["MRPassive"]
    verdict = (
        "agrees" if g_firm < g_soft else "DISAGREES: gain firm ctl − soft ctl not better than soft ctl − MRPassive"
    )
    assert f"{verdict} (firm ctl − soft ctl = {g_firm:+.4g} vs soft ctl − MRPassive = {g_soft:+.4g})" in md
    assert "cannot check; not run: NMPC" in md.split("gain with a case not run")[1].split("\n")[0]
    assert "crashed: failed — worker process died" in md
    html = paths["html"].read_text()
    imgs = re.findall(r"<img [^>]*src='([^']+)'", html)
    assert len(imgs) >= 4 and all(src.startswith("data:image/png;base64,") for src in imgs)
    assert not re.search(r"(src|href)=['\"](http|file|/)", html)
    assert len(list(paths["figures"].glob("*.png"))) == len(imgs)


def test_report_cli_accepts_run_folders_and_rejects_empty(sweep_dir, tmp_path: Path) -> None:
    folder, _ = sweep_dir
    runs = folder / "cases"  # a folder of run folders (the failed case has none and is skipped)
    assert cli_main(["report", str(runs), str(runs / "case_000"), "--out", str(tmp_path / "r")]) == 0
    md = (tmp_path / "r" / "report.md").read_text()
    assert "## runs" in md and "## cases" in md and "| case_001 |" in md
    (tmp_path / "empty").mkdir()
    assert cli_main(["report", str(tmp_path / "empty"), "--out", str(tmp_path / "r2")]) == 2


class _Tables(HTMLParser):
    """The rows (lists of cell texts) of every table in an HTML document, and its <img> tags."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self.images: list[dict[str, str | None]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.images.append(dict(attrs))

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None and self.rows:
            self.rows[-1].append(" ".join("".join(self._cell).split()))
            self._cell = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)


#: Flags for a headless Chromium that does not touch the network, the GPU or the user's profile.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def _chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"  # a fresh one per start
    return subprocess.run(
        [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
        check=True,
        timeout=120,
        capture_output=True,
        text=True,
    )


@pytest.mark.timeout(600)  # two Chromium starts: 30-80 s on a loaded 2-core machine
def test_html_renders_in_headless_chromium(sweep_dir, tmp_path: Path) -> None:
    """What a reader of the HTML sees in a real browser: the KPI tables with the run's numbers
    (from the DOM Chromium builds) and the plots drawn (coloured plot lines in a screenshot).
    CI installs Chromium (.ci/run); there this test must run, elsewhere it skips without it."""
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("Chromium is not installed but CI=true: .ci/run installs it (apt-get install chromium)")
        pytest.skip("Chromium not installed (CI installs it; apt-get install chromium)")
    from matplotlib import image as mpimg

    folder, kpis = sweep_dir
    paths = write_report([folder], tmp_path / "rep", "toy report")
    url = paths["html"].resolve().as_uri()
    dom = _Tables()
    dom.feed(_chromium(tmp_path, "--dump-dom", url).stdout)
    rows = [r for r in dom.rows if r]
    assert rows, "no table rows in the rendered page"
    st = {k: v["settling_time"] for k, v in kpis.items()}
    # Table 8.3 layout as in the markdown: (case, settling time) pairs, and the thesis comparison
    assert ["MRPassive", f"{st['MRPassive']:.4f}", "firm ctl", f"{st['firm ctl']:.4f}"] in rows
    assert [
        "MRPassive",
        "Settling Time [s]",
        f"{st['MRPassive']:.4f}",
        "2.7250",
        f"{st['MRPassive'] - 2.725:.4f}",
    ] in rows
    assert any(r[0] == "soft ctl" and f"{st['soft ctl']:.4f}" in r for r in rows)
    assert len(dom.images) >= 4 and all(str(i.get("src", "")).startswith("data:image/png;base64,") for i in dom.images)
    shot = tmp_path / "shot.png"
    _chromium(tmp_path, "--window-size=1200,4000", "--hide-scrollbars", f"--screenshot={shot}", url)
    img = mpimg.imread(shot)[..., :3]  # RGB floats in [0, 1]
    assert img.shape[0] >= 1000 and img.shape[1] >= 1000
    grey = img.mean(axis=2)
    # non-blank: dark text and lines on white give contrast and many grey levels
    assert grey.std() > 0.04 and (grey < 0.5).mean() > 0.002 and len(np.unique(grey)) > 50
    # the plots are drawn: saturated (plot-line) colour exists only in the figures, not in the text
    chroma = img.max(axis=2) - img.min(axis=2)
    assert (chroma > 0.3).mean() > 1e-3, f"{(chroma > 0.3).mean():.2e} of the pixels are coloured"
