"""mr-cosim: co-simulation of semi-active MR suspension and its controllers on roads and soft soil.

The public Python API (:mod:`mr_cosim.api`), importable from here::

    import mr_cosim
    result = mr_cosim.run("scenarios/quarter_car_bump.json", {"damper.I_cmd": 1.1})
    result.frame, result.kpis, result.metadata

Subpackages: :mod:`mr_cosim.components` (physics and control), :mod:`mr_cosim.fmus` (the FMU
slaves and their builder), :mod:`mr_cosim.orchestrator` (the generic FMI 2.0 master); the
``cosim`` command line lives in :mod:`mr_cosim.cli`.
"""

__version__ = "0.1.0"

_API = ("SimulationResult", "Validation", "build_fmus", "run", "sweep", "validate")


def __getattr__(name: str):  # noqa: ANN202 - PEP 562: the API loads on first use, so `cosim --help` stays fast
    if name in _API:
        from mr_cosim import api

        return getattr(api, name)
    raise AttributeError(f"module 'mr_cosim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])


__all__ = ["__version__", *_API]
