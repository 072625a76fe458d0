"""``cosim report``: the thesis's Chapter 8 tables, plots and provenance from result folders.

Accepted folders: a ``cosim run`` result folder (``metadata.json``), a folder of such folders
(one group), or a ``cosim sweep`` output (``sweep.json`` + ``results.parquet``; one group whose
case labels, thesis values and qualitative findings come from the sweep file).  Per group:

- settling time of the sprung displacement (KPI kind ``settling_time``), layout of Tables 8.3/8.6;
- damper energy at 12 V (kind ``energy``, Eq. 8.2), layout of Tables 8.4, 8.5, 8.7;
- KPI1/KPI2 (kinds ``kpi1``/``kpi2``, Eqs. 6.1/6.2), layout of Tables 8.8–8.10;
- our values beside the thesis's (when the sweep file gives them) and the thesis's qualitative
  findings checked against our numbers ("agrees" / "DISAGREES" — never tuned);
- time series of the KPI signals and the acceleration spectrum (Fig. 8.5), every case overlaid;
- provenance: scenario file and name, FMU GUIDs/hashes, package versions of each run.

KPI columns are found by KPI *kind* in each run's resolved scenario, so any KPI names work.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from mr_cosim.report_plots import overlay_spectra, overlay_time_series
from mr_cosim.report_render import Figure, Heading, Para, Report, Table, to_html, to_markdown

#: KPI kinds the thesis tables use, and their table headings.
TABLE_KINDS = {"settling_time": "Settling Time [s]", "energy": "Energy Consumed [J]", "kpi1": "KPI₁", "kpi2": "KPI₂"}
_SIGNAL_LABELS = {
    "kpi1": "sprung acceleration [m/s²]",
    "settling_time": "sprung displacement [m]",
    "energy": "damper current [A]",
}


class ReportError(ValueError):
    """A folder given to ``cosim report`` holds no run or sweep results (message names it)."""


@dataclass
class CaseResult:
    """One run: its label, folder, metadata, KPIs by kind and status."""

    label: str
    folder: Path
    metadata: dict[str, Any]
    kpis: dict[str, Any]
    status: str
    error: str = ""
    thesis: dict[str, float] = field(default_factory=dict)

    def kpi_by_kind(self, kind: str) -> float:
        """A KPI by name, or by kind: the first KPI of that kind, except ``energy``, which is the
        sum over every damper (the full car has one energy KPI per corner).  NaN when absent/failed."""

        def num(v: Any) -> float:
            return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan

        if kind in self.kpis:
            return num(self.kpis[kind])
        values = [
            num(self.kpis.get(spec["name"]))
            for spec in self.metadata.get("resolved", {}).get("kpis", [])
            if spec.get("kind") == kind
        ]
        if not values:
            return math.nan
        return float(sum(values)) if kind == "energy" else values[0]

    def signal_of_kind(self, kind: str) -> str | None:
        for spec in self.metadata.get("resolved", {}).get("kpis", []):
            if spec.get("kind") == kind:
                return spec["signal"]
        return None

    def frame(self) -> pd.DataFrame | None:
        path = self.folder / "results.parquet"
        return pd.read_parquet(path) if path.is_file() else None


@dataclass
class Group:
    title: str
    source: Path
    cases: list[CaseResult]
    description: str = ""
    findings: list[dict[str, Any]] = field(default_factory=list)
    code_version: str = ""


def _read_json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.is_file() else {}


def load_run(folder: Path, label: str | None = None) -> CaseResult:
    meta = _read_json(folder / "metadata.json")
    if not meta:
        raise ReportError(f"{folder}: no metadata.json (not a cosim run result folder)")
    kpis = meta.get("kpis") or _read_json(folder / "kpis.json").get("kpis", {})
    name = meta.get("scenario", {}).get("name") or folder.name
    return CaseResult(
        label or name, folder, meta, kpis, "complete" if meta.get("complete") else "incomplete", meta.get("error") or ""
    )


def load_sweep_group(folder: Path) -> Group:
    manifest = _read_json(folder / "sweep.json")
    table = pd.read_parquet(folder / "results.parquet")
    by_id = {c["case_id"]: c for c in manifest.get("cases", [])}
    cases = []
    for row in table.to_dict("records"):
        case_dir = folder / row["result_dir"]
        meta = _read_json(case_dir / "metadata.json")
        kpis = meta.get("kpis") or {}
        status = row["status"]
        cases.append(
            CaseResult(
                row["label"],
                case_dir,
                meta,
                kpis if status == "complete" else {},
                status,
                row.get("error") or "",
                by_id.get(row["case_id"], {}).get("thesis", {}),
            )
        )
    sweep = manifest.get("sweep", {})
    return Group(
        sweep.get("name", folder.name),
        folder,
        cases,
        sweep.get("description", ""),
        sweep.get("findings", []),
        manifest.get("code_version", ""),
    )


def collect(folders: list[Path]) -> list[Group]:
    """Groups of runs from the given folders (see the module docstring)."""
    groups: list[Group] = []
    loose: list[CaseResult] = []
    for folder in folders:
        folder = Path(folder)
        if not folder.is_dir():
            raise ReportError(f"{folder}: not a directory")
        if (folder / "sweep.json").is_file() and (folder / "results.parquet").is_file():
            groups.append(load_sweep_group(folder))
        elif (folder / "metadata.json").is_file():
            loose.append(load_run(folder))
        else:
            runs = sorted(p for p in folder.iterdir() if (p / "metadata.json").is_file())
            if not runs:
                raise ReportError(f"{folder}: holds no metadata.json, sweep.json or run sub-folders")
            groups.append(Group(folder.name, folder, [load_run(p, p.name) for p in runs]))
    if loose:
        groups.insert(0, Group("runs", Path("."), loose))
    return groups


# -- tables ---------------------------------------------------------------------------------


def paired_table(cases: list[CaseResult], kind: str, case_header: str) -> Table:
    """Two (case, value) pairs per row, as Tables 8.3–8.7 print them."""
    values = [(c.label, c.kpi_by_kind(kind)) for c in cases]
    rows = []
    half = (len(values) + 1) // 2
    for i in range(half):
        left = values[i]
        right = values[i + half] if i + half < len(values) else ("", None)
        rows.append([left[0], left[1], right[0], right[1]])
    return Table([case_header, TABLE_KINDS[kind], case_header, TABLE_KINDS[kind]], rows)


def kpi_table(cases: list[CaseResult]) -> Table:
    """Model type | KPI1 | KPI2 | sum (Tables 8.8–8.10; the thesis ranks by the sum)."""
    rows = []
    for c in cases:
        k1, k2 = c.kpi_by_kind("kpi1"), c.kpi_by_kind("kpi2")
        rows.append([c.label, k1, k2, k1 + k2])
    return Table(["Model Type", "KPI₁", "KPI₂", "KPI₁ + KPI₂"], rows)


def thesis_comparison(cases: list[CaseResult]) -> Table | None:
    rows = []
    for c in cases:
        for kind, ref in c.thesis.items():
            ours = c.kpi_by_kind(kind)
            rows.append([c.label, TABLE_KINDS.get(kind, kind), ours, float(ref), ours - float(ref)])
    return Table(["Case", "Quantity", "ours", "thesis", "ours − thesis"], rows) if rows else None


def check_finding(cases: list[CaseResult], finding: dict[str, Any]) -> list[Any]:
    """One row: claim, KPI, our values and the verdict on the pairs we ran (mode ``gain``: on the
    two differences, see :class:`mr_cosim.sweeps.FindingSpec`).

    ``agrees`` / ``DISAGREES: a not better than b`` over the (better, than) pairs whose both cases
    have the KPI, followed by ``not run: …`` for the cases that are missing; ``cannot check`` when
    no pair is available.
    """
    by_label = {c.label: c for c in cases}
    kind = finding["kpi"]
    sign = 1.0 if finding.get("better", "higher") == "higher" else -1.0

    def have(n: str) -> bool:
        return n in by_label and not math.isnan(by_label[n].kpi_by_kind(kind))

    names = list(dict.fromkeys(finding["cases"] + finding["than"]))
    missing = [n for n in names if not have(n)]
    ours = ", ".join(f"{n}: {by_label[n].kpi_by_kind(kind):.4g}" for n in names if have(n))
    if finding.get("mode", "all") == "gain":
        return _check_gain(finding, by_label, kind, sign, ours, missing)
    if finding.get("mode", "all") == "each":
        pairs = list(zip(finding["cases"], finding["than"]))
    else:
        pairs = [(a, b) for a in finding["cases"] for b in finding["than"]]
    pairs = [(a, b) for a, b in pairs if have(a) and have(b)]
    note = f"; not run: {', '.join(missing)}" if missing else ""
    if not pairs:
        return [finding["claim"], kind, ours, f"cannot check{note}"]
    bad = [(a, b) for a, b in pairs if not sign * (by_label[a].kpi_by_kind(kind) - by_label[b].kpi_by_kind(kind)) > 0]
    verdict = "agrees" if not bad else "DISAGREES: " + "; ".join(f"{a} not better than {b}" for a, b in bad)
    checked = ", ".join(f"{a} vs {b}" for a, b in pairs)
    return [finding["claim"], kind, ours, f"{verdict} ({checked}){note}"]


def _check_gain(
    finding: dict[str, Any], by_label: dict[str, CaseResult], kind: str, sign: float, ours: str, missing: list[str]
) -> list[Any]:
    """Mode ``gain``: (cases[0] - cases[1]) better than (than[0] - than[1]) on ``kind``."""
    if missing:
        return [finding["claim"], kind, ours, f"cannot check; not run: {', '.join(missing)}"]
    (a, a0), (b, b0) = finding["cases"], finding["than"]
    ga = by_label[a].kpi_by_kind(kind) - by_label[a0].kpi_by_kind(kind)
    gb = by_label[b].kpi_by_kind(kind) - by_label[b0].kpi_by_kind(kind)
    what = f"{a} − {a0} = {ga:+.4g} vs {b} − {b0} = {gb:+.4g}"
    verdict = "agrees" if sign * (ga - gb) > 0 else f"DISAGREES: gain {a} − {a0} not better than {b} − {b0}"
    return [finding["claim"], kind, ours, f"{verdict} ({what})"]


def all_kpis_table(cases: list[CaseResult]) -> Table:
    names: list[str] = []
    for c in cases:
        names += [k for k in c.kpis if k not in names]
    rows = [
        [c.label, c.status]
        + [c.kpis.get(k) if isinstance(c.kpis.get(k), (int, float)) else None for k in names]
        + [c.metadata.get("wall_time_s"), c.error[:120]]
        for c in cases
    ]
    return Table(["Case", "status"] + names + ["wall time [s]", "error"], rows)


def provenance_table(cases: list[CaseResult]) -> Table:
    rows = []
    for c in cases:
        meta = c.metadata
        fmus = "; ".join(
            f"{n}={v.get('model_name')} {str(v.get('sha256', ''))[:10]}"
            for n, v in sorted(meta.get("fmus", {}).items())
        )
        rows.append(
            [
                c.label,
                meta.get("scenario_file") or "",
                meta.get("scenario", {}).get("name", ""),
                meta.get("simulated_time_s"),
                fmus,
            ]
        )
    return Table(["Case", "scenario file", "scenario name", "simulated [s]", "FMUs (model, sha256)"], rows)


def versions_table(cases: list[CaseResult]) -> Table:
    seen: dict[str, set[str]] = {}
    for c in cases:
        for k, v in c.metadata.get("versions", {}).items():
            seen.setdefault(k, set()).add(str(v))
        if c.metadata.get("platform"):
            seen.setdefault("platform", set()).add(c.metadata["platform"])
    return Table(["package", "version(s)"], [[k, ", ".join(sorted(v))] for k, v in sorted(seen.items())])


# -- assembling -------------------------------------------------------------------------------


def group_figures(group: Group, index: int) -> list[Figure]:
    ok = [c for c in group.cases if c.status == "complete" and c.metadata]
    figures: list[Figure] = []
    if not ok:
        return figures
    frames = {c.label: c.frame() for c in ok}
    frames = {k: v for k, v in frames.items() if v is not None and len(v) > 2}
    for kind in ("kpi1", "settling_time", "energy"):
        signal = ok[0].signal_of_kind(kind)
        use = {k: f for k, f in frames.items() if signal and signal in f.columns}
        if not use:
            continue
        label = _SIGNAL_LABELS[kind]
        figures.append(
            Figure(
                overlay_time_series(use, signal, f"{signal}: {label}"),
                f"{group.title}: {signal} ({label})",
                f"g{index:02d}_{kind}_time.png",
            )
        )
        if kind == "kpi1":
            figures.append(
                Figure(
                    overlay_spectra(use, signal, signal),
                    f"{group.title}: amplitude spectrum of {signal} (cf. Fig. 8.5)",
                    f"g{index:02d}_{kind}_fft.png",
                )
            )
    return figures


def build_report(groups: list[Group], title: str = "mr-cosim study report") -> Report:
    rep = Report(title)
    for i, g in enumerate(groups):
        rep.add(Heading(g.title, 2))
        if g.description:
            rep.add(Para(g.description))
        n_ok = sum(c.status == "complete" for c in g.cases)
        rep.add(Para(f"{n_ok} of {len(g.cases)} runs complete (source: {g.source})."))
        failed = [c for c in g.cases if c.status != "complete"]
        for c in failed:
            rep.add(Para(f"{c.label}: {c.status} — {c.error}"))
        cases = [c for c in g.cases if c.status == "complete"]
        if any(not math.isnan(c.kpi_by_kind("settling_time")) for c in cases):
            t = paired_table(cases, "settling_time", "Case")
            t.caption = "Settling time (2 %) of the sprung mass displacement (layout of Tables 8.3, 8.6)"
            rep.add(t)
        if any(not math.isnan(c.kpi_by_kind("energy")) for c in cases):
            t = paired_table(cases, "energy", "Controller Type")
            t.caption = "Energy consumed by the MR damper at a constant 12 V, Eq. 8.2 (layout of Tables 8.4, 8.5, 8.7)"
            rep.add(t)
        if any(not math.isnan(c.kpi_by_kind("kpi1")) for c in cases):
            t = kpi_table(cases)
            t.caption = "Key performance indices, Eqs. 6.1/6.2 (layout of Tables 8.8–8.10)"
            rep.add(t)
        cmp_table = thesis_comparison(cases)
        if cmp_table is not None:
            cmp_table.caption = "Our values beside the thesis's"
            rep.add(cmp_table)
        if g.findings:
            rep.add(
                Table(
                    ["Thesis finding", "KPI", "our values", "our result"],
                    [check_finding(cases, f) for f in g.findings],
                    "Qualitative findings of the thesis, checked",
                )
            )
        t = all_kpis_table(g.cases)
        t.caption = "All KPIs of every run"
        rep.add(t)
        for fig in group_figures(g, i):
            rep.add(fig)
        rep.add(Heading(f"Provenance: {g.title}", 3))
        if g.code_version:
            rep.add(Para(f"Code version (git describe) of the sweep: {g.code_version}."))
        rep.add(provenance_table(g.cases))
        rep.add(versions_table(g.cases))
    return rep


def write_report(folders: list[Path], out: Path, title: str = "mr-cosim study report") -> dict[str, Path]:
    """Write ``out/report.html`` (self-contained), ``out/report.md`` and ``out/figures/*.png``."""
    groups = collect(folders)
    rep = build_report(groups, title)
    out.mkdir(parents=True, exist_ok=True)
    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    for b in rep.blocks:
        if isinstance(b, Figure):
            (fig_dir / b.name).write_bytes(b.png)
    paths = {"html": out / "report.html", "markdown": out / "report.md", "figures": fig_dir}
    paths["html"].write_text(to_html(rep), encoding="utf-8")
    paths["markdown"].write_text(to_markdown(rep), encoding="utf-8")
    return paths
