"""A generic FMI 2.0 co-simulation master (speaks FMI only; never imports ``components``).

Entry points: :func:`mr_cosim.orchestrator.runner.prepare` (load + validate a scenario against its FMUs)
and :func:`mr_cosim.orchestrator.runner.run_prepared` (simulate and write results);
:func:`mr_cosim.orchestrator.master.simulate` for an already-validated scenario;
:func:`mr_cosim.orchestrator.ssp.export_ssp` for the SSP 1.0 package.
"""
