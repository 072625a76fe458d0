"""``cosim fit-damper``: identify MR-damper models from sinusoidal test data (thesis Section 3.4).

Usage::

    cosim fit-damper DATA.csv --model modNVEP [--model NVEP ...] [--robust bisquare] [--out DIR]
    cosim fit-damper --defaults --out mr_cosim/data/damper_rd8041.json

Input CSV (one header line, comma separated, SI units; one row per sample):

==================  ======  ===========================================================
column              unit    meaning
==================  ======  ===========================================================
``time_s``          s       sample time, strictly increasing within each test case
``displacement_m``  m       piston displacement (extension positive)
``force_N``         N       measured damper force (positive resisting extension)
``current_A``       A       constant coil current of the test (>= 0)
``frequency_Hz``    Hz      optional: test frequency; without it each case's frequency
                            is fitted with the first-order Fourier model
==================  ======  ===========================================================

Rows with equal ``current_A`` (and ``frequency_Hz``) form one test case; cases may follow each
other in any order and each case's time may start anywhere. Each case needs at least 50 samples.
Any missing column, non-numeric or empty cell, non-finite value, negative current, non-positive
frequency or non-increasing time is reported with its column and CSV line, and nothing is
written.

For each case and model the displacement is smoothed by a first-order Fourier fit
(Section 3.4.1) and the model fitted by nonlinear least squares of Eq. 3.18 with the chosen
robust option (Table A.1), starting values after Table 3.1 (components/identification/damper_fit.py).

Outputs in ``--out`` (default ``results/fit_damper_<csv name>``), written to a temporary
folder and moved into place only when everything succeeded:

* ``parameters.csv`` — long format: model, current_A, frequency_Hz, parameter, unit, value,
  ci95_low, ci95_high, at_bound;
* ``parameters.md`` — per model and frequency: parameters (rows) × currents (columns);
* ``rmse.csv`` / ``rmse.md`` — RMSE force values [N], models (rows) × currents (columns), one
  block per frequency (the layout of thesis Table 3.2);
* ``damper_tables_<f>Hz.json`` — per frequency, the fitted current tables of every model in the
  project's damper data-file format (``mr_cosim.datafiles.save_damper_tables``; load with
  ``mr_cosim.datafiles.load_damper_tables``), with provenance;
* ``report.json`` — settings, CSV checksum, convergence per fit, leave-one-out results;
* ``plots/<model>_<I>A_<f>Hz.png`` — measured vs fitted force over velocity and displacement
  (skip with ``--no-plot``).

``--leave-one-out I`` repeats the thesis's table-interpolation check (Fig. 3.6): the case at
current ``I`` is removed, its parameters interpolated from the other currents of the same
frequency, and the interpolated model's RMSE compared with the best fit's.

``--defaults`` regenerates the project's default RD-8041 data file, the one documented way to
rebuild ``mr_cosim/data/damper_rd8041.json``: HBV tables from the tech sheet
(components/damper/defaults.py) and NVEP, modNVEP, Bouc–Wen tables fitted with this tool to the
tech-sheet reference loops (components/identification/defaults_fit.py; NVEP/modNVEP jointly to the 1, 6
and 15 Hz loops of each current, Bouc–Wen to the 1 Hz loop). ``--currents`` fits only some
table rows (each row is fitted independently, so they equal the full run's rows). The
``Linear`` part is not fitted: it is the thesis's K_d = 3035 N s/m (Tables 8.1/8.2, the
Linear Damping case of Section 8.3) as a one-row, current-independent table
(:func:`linear_damper_part`).

``--model Linear`` (and ``--model all``, which includes it) fits the linear (equivalent
viscous) damper ``F = C_d v`` to each case: Eq. 3.18 is linear in ``C_d``, so the closed-form
least-squares slope is the start and the fit (components/identification/damper_fit.py).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import platform
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mr_cosim import __version__

#: Required CSV columns (units in the names) and the optional one.
REQUIRED_COLUMNS: tuple[str, ...] = ("time_s", "displacement_m", "force_N", "current_A")
OPTIONAL_COLUMNS: tuple[str, ...] = ("frequency_Hz",)


class InputError(ValueError):
    """Bad user input (CSV content or options): reported, nothing written, exit code 2."""


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from mr_cosim.components.damper.table import MODEL_NAMES
    from mr_cosim.components.identification.robust_least_squares import ROBUST_OPTIONS

    p = sub.add_parser(
        "fit-damper",
        help="fit MR-damper models to sinusoidal test data (CSV) -> parameter/RMSE tables, data file, plots",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("csv", nargs="?", type=Path, help="test data CSV (see the column table above)")
    p.add_argument(
        "--model",
        action="append",
        choices=MODEL_NAMES + ("all",),
        default=None,
        help="model to fit; repeat for several, 'all' for every model including Linear "
        "(F = C_d v, linear least squares) (default: modNVEP)",
    )
    p.add_argument(
        "--robust",
        choices=ROBUST_OPTIONS,
        default="off",
        help="robust option of Table A.1: off (plain Eq. 3.18), lar, bisquare (default: %(default)s)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/fit_damper_<csv name>); with --defaults the JSON file",
    )
    p.add_argument(
        "--leave-one-out",
        type=float,
        default=None,
        metavar="CURRENT_A",
        help="hold out the case at this current and check table interpolation (Fig. 3.6)",
    )
    p.add_argument("--no-plot", action="store_true", help="skip the PNG plots")
    p.add_argument(
        "--defaults",
        action="store_true",
        help="regenerate the default RD-8041 damper data file (needs --out FILE, no CSV)",
    )
    p.add_argument(
        "--currents",
        type=str,
        default=None,
        metavar="I1,I2,...",
        help="with --defaults: fit only these table currents [A] (quick partial document)",
    )
    p.add_argument(
        "--measured",
        action="store_true",
        help="fit every model to the synthetic 'measured' RD-8041 tests (Study 1's damper "
        "data, components/damper/measured.py); needs --out FILE, no CSV",
    )
    p.add_argument(
        "--write-measured-csv",
        type=Path,
        default=None,
        metavar="CSV",
        help="with --measured: also write the synthetic tests in this command's CSV format",
    )
    p.set_defaults(func=run)


# ------------------------------------------------------------------------ CSV input
def read_test_csv(path: Path) -> list[Any]:
    """Read and fully validate a test-data CSV; return ``DamperTestCase`` objects.

    Raises:
        InputError: naming the file, column and CSV line of the first problem found.
    """
    import numpy as np
    import pandas as pd

    from mr_cosim.components.identification.damper_fit import MIN_SAMPLES, DamperTestCase

    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV file ({str(exc).strip()})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(
            f"{path}: missing column(s) {missing}; expected {list(REQUIRED_COLUMNS)} "
            f"(optional {list(OPTIONAL_COLUMNS)}), found {list(frame.columns)}"
        )
    if frame.empty:
        raise InputError(f"{path}: no data rows")
    cols = list(REQUIRED_COLUMNS) + [c for c in OPTIONAL_COLUMNS if c in frame.columns]
    values: dict[str, np.ndarray] = {}
    for c in cols:
        text = frame[c].str.strip()
        num = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(num)
        if bad.any():
            k = int(np.argmax(bad))
            what = "empty" if text.iloc[k] == "" else f"{text.iloc[k]!r} is not a finite number"
            raise InputError(f"{path}: column {c}, line {k + 2}: {what} (NaN/empty rows are not accepted)")
        values[c] = num
    line = np.arange(len(frame)) + 2
    if np.any(values["current_A"] < 0.0):
        k = int(np.argmax(values["current_A"] < 0.0))
        raise InputError(
            f"{path}: column current_A, line {line[k]}: current must be >= 0 A, got {values['current_A'][k]}"
        )
    has_f = "frequency_Hz" in values
    if has_f and np.any(values["frequency_Hz"] <= 0.0):
        k = int(np.argmax(values["frequency_Hz"] <= 0.0))
        raise InputError(
            f"{path}: column frequency_Hz, line {line[k]}: frequency must be > 0 Hz, got {values['frequency_Hz'][k]}"
        )
    keys = list(zip(values["current_A"], values["frequency_Hz"] if has_f else [None] * len(frame)))
    order: list[tuple[float, float | None]] = []
    for key in keys:
        if key not in order:
            order.append(key)
    cases = []
    for cur, freq in order:
        sel = np.array([k == (cur, freq) for k in keys])
        name = f"case {cur:g} A" + (f", {freq:g} Hz" if freq is not None else "")
        t = values["time_s"][sel]
        if t.size < MIN_SAMPLES:
            raise InputError(f"{path}: {name}: too few samples ({t.size}); need at least {MIN_SAMPLES}")
        dt = np.diff(t)
        if np.any(dt <= 0.0):
            k = int(np.argmax(dt <= 0.0))
            ln = line[sel]
            raise InputError(
                f"{path}: {name}: column time_s must be strictly increasing within a case; "
                f"line {ln[k + 1]} ({t[k + 1]} s) follows line {ln[k]} ({t[k]} s)"
            )
        if np.ptp(values["displacement_m"][sel]) == 0.0:
            raise InputError(f"{path}: {name}: column displacement_m is constant (no motion to fit)")
        try:
            cases.append(
                DamperTestCase(
                    t,
                    values["displacement_m"][sel],
                    values["force_N"][sel],
                    float(cur),
                    None if freq is None else float(freq),
                    label=name,
                )
            )
        except ValueError as exc:
            raise InputError(f"{path}: {name}: {exc}") from None
    return cases


# ------------------------------------------------------------------------ outputs
def _fmt(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.6g}"


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def _write_tables(tmp: Path, fits_by_model: dict[str, list[Any]]) -> None:
    import pandas as pd

    from mr_cosim.components.damper.table import PARAM_SPECS
    from mr_cosim.components.identification.fit_batch import rmse_table

    rows = []
    for model, fits in fits_by_model.items():
        units = {s.name: s.unit for s in PARAM_SPECS[model]}
        for ft in fits:
            for n, v in ft.params.items():
                rows.append(
                    {
                        "model": model,
                        "current_A": ft.current_A,
                        "frequency_Hz": ft.frequency_Hz,
                        "parameter": n,
                        "unit": units[n],
                        "value": v,
                        "ci95_low": ft.ci_low.get(n, v),
                        "ci95_high": ft.ci_high.get(n, v),
                        "at_bound": n in ft.at_bound,
                        "fixed": n not in ft.ci_low,
                    }
                )
    pd.DataFrame(rows).to_csv(tmp / "parameters.csv", index=False, float_format="%.10g")

    md = ["# Fitted damper parameters\n"]
    rm_rows, rm_md = [], ["# RMSE force values [N] (layout of thesis Table 3.2)\n"]
    freqs = sorted({_fkey(ft.frequency_Hz) for fits in fits_by_model.values() for ft in fits})
    for f in freqs:
        per = {m: [ft for ft in fits if _fkey(ft.frequency_Hz) == f] for m, fits in fits_by_model.items()}
        for model, fits in per.items():
            fits = sorted(fits, key=lambda g: g.current_A)
            md.append(f"\n## {model} at {f:g} Hz\n\n")
            header = ["parameter", "unit"] + [f"{g.current_A:g} A" for g in fits]
            units = {s.name: s.unit for s in PARAM_SPECS[model]}
            body = [[n, units[n]] + [_fmt(g.params[n]) for g in fits] for n in fits[0].params]
            body.append(["RMSE", "N"] + [_fmt(g.rmse_N) for g in fits])
            md.append(_markdown_table(header, body))
        models, currents, rm = rmse_table(per)
        for i, m in enumerate(models):
            for j, c in enumerate(currents):
                rm_rows.append(
                    {
                        "frequency_Hz": f,
                        "model": m,
                        "current_A": c,
                        "rmse_N": None if not math.isfinite(rm[i, j]) else rm[i, j],
                    }
                )
        rm_md.append(f"\n## {f:g} Hz\n\n")
        rm_md.append(
            _markdown_table(
                ["Model Type"] + [f"{c:g} A" for c in currents],
                [[m] + [_fmt(v) for v in rm[i]] for i, m in enumerate(models)],
            )
        )
    (tmp / "parameters.md").write_text("".join(md))
    wide = pd.DataFrame(rm_rows).pivot_table(
        index=["frequency_Hz", "model"], columns="current_A", values="rmse_N", sort=False
    )
    wide.columns = [f"rmse_N_at_{c:g}A" for c in wide.columns]
    wide.to_csv(tmp / "rmse.csv", float_format="%.6g")
    (tmp / "rmse.md").write_text("".join(rm_md))


def _fkey(f: float) -> float:
    from mr_cosim.components.identification.fit_batch import _frequency_key

    return _frequency_key(f)


def _data_documents(fits_by_model: dict[str, list[Any]], source: str, robust: str) -> dict[float, dict[str, Any]]:
    import numpy as np
    import scipy

    from mr_cosim.components.damper.table import PARAM_SPECS
    from mr_cosim.components.identification.fit_batch import tables_from_fits
    from mr_cosim.datafiles import DAMPER_FORMAT

    docs: dict[float, dict[str, Any]] = {}
    for model, fits in fits_by_model.items():
        for f, table in tables_from_fits(fits).items():
            group = sorted((g for g in fits if _fkey(g.frequency_Hz) == f), key=lambda g: g.current_A)
            doc = docs.setdefault(
                f,
                {
                    "format": DAMPER_FORMAT,
                    "format_version": 1,
                    "damper": f"identified from {source}",
                    "units": {"current_A": "A", "frequency_Hz": "Hz", "fit_rmse_N": "N"},
                    "sign_convention": (
                        "x_rel [m], v_rel [m/s] extension positive; F_d [N] positive "
                        "when resisting extension (as in the input CSV)"
                    ),
                    "generated_by": {
                        "code": "cosim fit-damper",
                        "mr-cosim": __version__,
                        "numpy": np.__version__,
                        "scipy": scipy.__version__,
                    },
                    "models": {},
                },
            )
            doc["models"][model] = {
                **table.to_dict(),
                "units": {s.name: s.unit for s in PARAM_SPECS[model]},
                "status": "fitted",
                "provenance": (
                    f"cosim fit-damper {source} (components/identification/damper_fit.py, Eq. 3.18, "
                    f"robust={robust!r}, Table 3.1 starts, Fourier-smoothed kinematics)"
                ),
                "fit_rmse_N": [g.rmse_N for g in group],
                "fit_converged": [bool(g.converged) for g in group],
            }
    return docs


def _plot_case(path: Path, case: Any, kin: Any, fits: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mr_cosim.components.identification.damper_fit import predict_force

    fig, (ax_v, ax_x) = plt.subplots(1, 2, figsize=(11, 4.5))
    ax_v.plot(kin.v_mps * 1e3, case.f_N, ".", ms=2, color="0.5", label="measured")
    ax_x.plot(case.x_m * 1e3, case.f_N, ".", ms=2, color="0.5", label="measured")
    for model, ft in fits.items():
        f_hat = predict_force(model, ft.params, kin)
        lab = f"{model} (RMSE {ft.rmse_N:.3g} N)"
        ax_v.plot(kin.v_mps * 1e3, f_hat, lw=1.2, label=lab)
        ax_x.plot(kin.x_m * 1e3, f_hat, lw=1.2, label=lab)
    ax_v.set_xlabel("velocity [mm/s]")
    ax_x.set_xlabel("displacement [mm]")
    for ax in (ax_v, ax_x):
        ax.set_ylabel("force [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(case.label)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _check_replaceable(out: Path) -> None:
    """Refuse to replace anything but an empty folder or an earlier ``cosim fit-damper`` output."""
    if not out.exists():
        return
    if out.is_dir():
        if not any(out.iterdir()):
            return
        try:
            if json.loads((out / "report.json").read_text()).get("command") == "cosim fit-damper":
                return
        except (OSError, ValueError):
            pass
    raise InputError(f"--out {out}: exists and is not an earlier cosim fit-damper output folder; choose a new folder")


def _move_into_place(tmp: Path, out: Path) -> None:
    if out.exists():
        if out.is_dir():
            shutil.rmtree(out)
        else:
            out.unlink()
    tmp.rename(out)


# ------------------------------------------------------------------------ entry
def run(args: argparse.Namespace) -> int:
    try:
        if args.defaults and args.measured:
            raise InputError("--defaults and --measured are two different data files; give one")
        if args.defaults:
            return _run_defaults(args)
        if args.measured:
            return _run_measured(args)
        if args.write_measured_csv is not None:
            raise InputError("--write-measured-csv only applies with --measured")
        return _run_csv(args)
    except InputError as exc:
        print(f"cosim fit-damper: {exc}; nothing written", file=sys.stderr)
        return 2


def _models(args: argparse.Namespace) -> list[str]:
    from mr_cosim.components.damper.table import MODEL_NAMES

    chosen = args.model or ["modNVEP"]
    if "all" in chosen:
        return list(MODEL_NAMES)
    return list(dict.fromkeys(chosen))


def _run_csv(args: argparse.Namespace) -> int:
    from mr_cosim.components.identification.damper_fit import fit_damper_model, smooth_test_case
    from mr_cosim.components.identification.fit_batch import leave_one_out

    if args.csv is None:
        raise InputError("give a test-data CSV (or --defaults)")
    if args.currents is not None:
        raise InputError("--currents only applies with --defaults")
    cases = read_test_csv(args.csv)
    models = _models(args)
    if args.leave_one_out is not None:
        currents = sorted({c.current_A for c in cases})
        if not any(abs(c - args.leave_one_out) < 1e-9 for c in currents):
            raise InputError(f"--leave-one-out: no case at {args.leave_one_out} A (cases at {currents} A)")
        if not currents[0] < args.leave_one_out < currents[-1]:
            raise InputError(
                f"--leave-one-out: {args.leave_one_out} A must lie strictly between the "
                f"lowest and highest tested currents ({currents[0]} ... {currents[-1]} A)"
            )
    out: Path = args.out or Path("results") / f"fit_damper_{args.csv.stem}"
    _check_replaceable(out)

    kins = [smooth_test_case(c) for c in cases]
    fits_by_model: dict[str, list[Any]] = {m: [] for m in models}
    for case, kin in zip(cases, kins):
        for m in models:
            ft = fit_damper_model(m, case, robust=args.robust, kinematics=kin)
            fits_by_model[m].append(ft)
            print(
                f"  {case.label:24s} {m:13s} RMSE {ft.rmse_N:9.4g} N{'' if ft.converged else '  (not converged)'}",
                flush=True,
            )
    loo = {}
    if args.leave_one_out is not None:
        for m in models:
            r = leave_one_out(cases, fits_by_model[m], args.leave_one_out)
            loo[m] = {
                "current_A": r.current_A,
                "frequency_Hz": r.frequency_Hz,
                "rmse_interpolated_N": r.rmse_interpolated_N,
                "rmse_best_fit_N": r.rmse_best_fit_N,
                "params_interpolated": r.params_interpolated,
                "params_best_fit": r.params_best_fit,
            }
            print(
                f"  leave-one-out {m} at {r.current_A:g} A: interpolated RMSE "
                f"{r.rmse_interpolated_N:.4g} N vs best fit {r.rmse_best_fit_N:.4g} N"
            )
    source = args.csv.name
    docs = _data_documents(fits_by_model, source, args.robust)
    report = {
        "command": "cosim fit-damper",
        "csv": str(args.csv),
        "csv_sha256": hashlib.sha256(args.csv.read_bytes()).hexdigest(),
        "models": models,
        "robust": args.robust,
        "cases": [
            {
                "label": c.label,
                "current_A": c.current_A,
                "frequency_Hz": k.fourier.frequency_Hz,
                "frequency_given": c.frequency_Hz is not None,
                "n_samples": int(c.t_s.size),
                "displacement_amplitude_m": k.fourier.amplitude_m,
                "fourier_rms_residual_m": k.fourier.rms_residual_m,
            }
            for c, k in zip(cases, kins)
        ],
        "fits": {
            m: [
                {
                    "current_A": f.current_A,
                    "frequency_Hz": f.frequency_Hz,
                    "rmse_N": f.rmse_N,
                    "converged": f.converged,
                    "at_bound": list(f.at_bound),
                    "start": f.start,
                }
                for f in fits
            ]
            for m, fits in fits_by_model.items()
        },
        "leave_one_out": loo,
        "versions": {"mr-cosim": __version__, "python": platform.python_version()},
    }

    from mr_cosim.datafiles import save_damper_tables

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".fit-damper-", dir=out.parent))
    try:
        _write_tables(tmp, fits_by_model)
        for f, doc in docs.items():
            save_damper_tables(tmp / f"damper_tables_{f:g}Hz.json", doc)
        (tmp / "report.json").write_text(json.dumps(report, indent=1, allow_nan=False) + "\n")
        if not args.no_plot:
            (tmp / "plots").mkdir()
            for k, (case, kin) in enumerate(zip(cases, kins)):
                fits = {m: fits_by_model[m][k] for m in models}
                name = f"{case.current_A:g}A_{kin.fourier.frequency_Hz:.3g}Hz"
                _plot_case(tmp / "plots" / f"{name}.png", case, kin, fits)
        _move_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    print(
        f"wrote {out}/ (parameters.csv/.md, rmse.csv/.md, "
        f"{', '.join(f'damper_tables_{f:g}Hz.json' for f in docs)}, report.json"
        f"{'' if args.no_plot else ', plots/'})"
    )
    return 0


def linear_damper_part() -> dict[str, Any]:
    """The ``Linear`` part of the default data file: the thesis's K_d, not a fit.

    One row at 0 A (``DamperTable`` clips every current to it, so the force ``C_d v`` does not
    depend on the current); validated as a :class:`~mr_cosim.components.damper.table.DamperTable`.
    """
    from mr_cosim.components.damper.models import THESIS_LINEAR_DAMPING_NSPM
    from mr_cosim.components.damper.table import PARAM_SPECS, DamperTable

    table = DamperTable.constant("Linear", {"C_d": THESIS_LINEAR_DAMPING_NSPM}, current_A=0.0)
    return {
        **table.to_dict(),
        "units": {s.name: s.unit for s in PARAM_SPECS["Linear"]},
        "status": "thesis",
        "provenance": (
            "Linear Damping case of thesis Section 8.3 (Tables 8.3, 8.6, 8.8): K_d = 3035 "
            "N s/m of Tables 8.1 (quarter car) and 8.2 (full car, 3035 I_4x4), 'the linear "
            "damping of the damper when there is no current supplied to the MR Damper'; "
            "F = C_d v (components/damper/models.linear_force), independent of current "
            "(one row at 0 A). Not fitted: cosim fit-damper --defaults copies it "
            "(mr_cosim.components.damper.models.THESIS_LINEAR_DAMPING_NSPM)."
        ),
    }


def _run_defaults(args: argparse.Namespace) -> int:
    from mr_cosim.components.damper.defaults import TABLE_CURRENTS_A
    from mr_cosim.components.identification.defaults_fit import build_fitted_damper_data
    from mr_cosim.datafiles import save_damper_tables

    if args.csv is not None:
        raise InputError("--defaults takes no CSV")
    if args.out is None:
        raise InputError("--defaults needs --out FILE (the shipped file is mr_cosim/data/damper_rd8041.json)")
    if args.model is not None or args.leave_one_out is not None:
        raise InputError(
            "--defaults fits NVEP, modNVEP and BoucWen itself (and adds the thesis's "
            "Linear K_d); drop --model/--leave-one-out"
        )
    currents: Sequence[float] = TABLE_CURRENTS_A
    if args.currents is not None:
        try:
            currents = [float(s) for s in args.currents.split(",") if s.strip()]
        except ValueError:
            raise InputError(f"--currents: expected comma-separated currents in A, got {args.currents!r}") from None
        unknown = [c for c in currents if not any(abs(c - t) < 1e-12 for t in TABLE_CURRENTS_A)]
        if not currents or unknown or sorted(set(currents)) != currents:
            raise InputError(
                f"--currents: expected increasing table currents from {list(TABLE_CURRENTS_A)}, got {args.currents!r}"
            )

    def progress(ft: Any, rmse_by_hz: Any) -> None:
        txt = "  ".join(f"{f:g} Hz {e:8.3f} N" for f, e in rmse_by_hz.items())
        print(
            f"  {ft.model:8s} I={ft.current_A:4.2f} A  RMSE {txt}{'' if ft.converged else '  (not converged)'}",
            flush=True,
        )

    doc = build_fitted_damper_data(robust=args.robust, progress=progress, currents_A=currents)
    doc["models"]["Linear"] = linear_damper_part()
    out: Path = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_dir = Path(tempfile.mkdtemp(prefix=".fit-damper-", dir=out.parent))
    try:
        written = save_damper_tables(tmp_dir / out.name, doc)
        written.replace(out)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    print(f"wrote {out}")
    return 0


def _run_measured(args: argparse.Namespace) -> int:
    from mr_cosim.components.damper import measured as meas
    from mr_cosim.components.identification.measured_fit import build_measured_damper_data
    from mr_cosim.datafiles import save_damper_tables

    if args.csv is not None:
        raise InputError("--measured takes no CSV (it generates its test data)")
    if args.out is None:
        raise InputError("--measured needs --out FILE (the shipped file is mr_cosim/data/damper_rd8041_measured.json)")
    if args.model is not None or args.leave_one_out is not None or args.currents is not None:
        raise InputError("--measured fits every model at every test current; drop --model/--leave-one-out/--currents")

    def progress(model: str, current_A: float, rmse_by_hz: Any) -> None:
        txt = "  ".join(f"{f:g} Hz {e:8.3f} N" for f, e in rmse_by_hz.items())
        print(f"  {model:12s} I={current_A:4.2f} A  RMSE {txt}", flush=True)

    if args.write_measured_csv is not None:
        rows = ["time_s,displacement_m,force_N,current_A,frequency_Hz"]
        for d in meas.measured_tests():
            rows += [
                f"{t:.6f},{x:.9e},{f:.6e},{d['current_A']:g},{d['frequency_Hz']:g}"
                for t, x, f in zip(d["t_s"], d["x_m"], d["f_N"])
            ]
        args.write_measured_csv.parent.mkdir(parents=True, exist_ok=True)
        args.write_measured_csv.write_text("\n".join(rows) + "\n")
        print(f"wrote {args.write_measured_csv}")
    doc = build_measured_damper_data(robust=args.robust, progress=progress)
    out: Path = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_dir = Path(tempfile.mkdtemp(prefix=".fit-damper-", dir=out.parent))
    try:
        written = save_damper_tables(tmp_dir / out.name, doc)
        written.replace(out)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    print(f"plant model (best fit): {doc['plant_model']}")
    print(f"wrote {out}")
    return 0
