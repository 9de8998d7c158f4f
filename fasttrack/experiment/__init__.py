"""The experiment layer: the application above the stages (docs/ARCHITECTURE.md).

``fasttrack run CONFIG`` = :func:`artefacts.prepare` → :func:`runner.run_job` for every job of
:func:`plan.plan_jobs` → :func:`collect.collect`; ``fasttrack sweep`` runs the same jobs in parallel
processes (:mod:`.sweep`). Every stage writes files under ``cfg.output`` and re-reads them, so a job
needs nothing but the config and its :class:`plan.Job`:

    cfg.output/
      models/<stamp>.h5            trained priors (reused while their stamp and inputs match)
      take/                        the studio take (video, plates, calibration, truth.h5)
      observations.h5              foreground masks and edge distance maps per frame and camera
      jobs/<job.key>.h5            one tracked run: estimates, errors, ESS, health, timings
      results.h5, report.md, *.png, overlay_<method>_<camera>.avi

* :mod:`.plan` — jobs, methods, camera sets;
* :mod:`.artefacts` — every ``ensure_*`` and every staleness rule (stamps, content digests);
* :mod:`.takes` — reading a take folder (with or without ground truth);
* :mod:`.runner` — one job: dynamics, likelihood, filter, stopwatch, health, the job file;
* :mod:`.collect` — results.h5, report.md, plots and overlays from the job files;
* :mod:`.sweep` — the jobs in parallel processes.
"""
