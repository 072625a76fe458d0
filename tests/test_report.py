"""cosim report: thesis-layout tables from run/sweep folders, findings verdicts, self-contained HTML
(rendered in headless Chromium when it is installed)."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mr_cosim.cli import main as cli_main
from mr_cosim.report import collect, write_report

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)

KPI_SPECS = [{"name": "KPI1", "kind": "kpi1", "signal": "body.Zdd_s"},
             {"name": "KPI2", "kind": "kpi2", "signal": "body.Zdd_s"},
             {"name": "settling_time", "kind": "settling_time", "signal": "body.Z_s"},
             {"name": "energy_FL", "kind": "energy", "signal": "damper.I_eff"},
             {"name": "energy_FR", "kind": "energy", "signal": "damper.I_eff"}]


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
    kpis = {"KPI1": rm.kpi1(acc), "KPI2": rm.kpi2(acc), "settling_time": rm.settling_time_s(t, z, final_value=0.0),
            "energy_FL": e, "energy_FR": e}
    folder.mkdir(parents=True)
    frame.to_parquet(folder / "results.parquet")
    meta = {"complete": True, "error": None, "scenario_file": f"scenarios/{name}.json", "scenario": {"name": name},
            "resolved": {"kpis": KPI_SPECS}, "fmus": {"body": {"model_name": "SprungBody", "sha256": "ab" * 32}},
            "versions": {"python": "3.x", "numpy": np.__version__}, "platform": "test", "kpis": kpis,
            "wall_time_s": 1.0, "simulated_time_s": 3.0}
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
        cases.append({"case_id": cid, "label": label, "thesis": {"settling_time": 2.725} if label == "MRPassive" else {}})
    rows.append({"case_id": "case_003", "label": "crashed", "status": "failed", "error": "worker process died",
                 "result_dir": "cases/case_003"})
    pd.DataFrame(rows).to_parquet(out / "results.parquet")
    findings = [{"claim": "controllers settle faster", "kpi": "settling_time", "better": "lower",
                 "cases": ["soft ctl", "firm ctl", "NMPC"], "than": ["MRPassive"]},
                {"claim": "the passive damper uses more energy", "kpi": "energy", "better": "higher",
                 "cases": ["MRPassive"], "than": ["firm ctl"]},
                {"claim": "firm control gains more settling time over soft than soft over passive", "mode": "gain",
                 "kpi": "settling_time", "better": "lower", "cases": ["firm ctl", "soft ctl"],
                 "than": ["soft ctl", "MRPassive"]},
                {"claim": "gain with a case not run", "mode": "gain", "kpi": "kpi1", "better": "higher",
                 "cases": ["NMPC", "MRPassive"], "than": ["soft ctl", "MRPassive"]}]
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
    verdict = "agrees" if g_firm < g_soft else "DISAGREES: gain firm ctl − soft ctl not better than soft ctl − MRPassive"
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


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed")
def test_html_renders_in_headless_chromium(sweep_dir, tmp_path: Path) -> None:
    from PIL import Image

    folder, _ = sweep_dir
    paths = write_report([folder], tmp_path / "rep", "toy report")
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,2400", f"--screenshot={shot}",
           paths["html"].resolve().as_uri()]
    subprocess.run(cmd, check=True, timeout=120, capture_output=True)
    img = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert img.shape[0] >= 1000
    # non-blank: dark text/lines on white and the coloured plot lines give many grey levels
    assert img.std() > 10 and (img < 128).mean() > 0.005 and len(np.unique(img)) > 50
