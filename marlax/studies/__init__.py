"""Studies: sweeps over configurations and seeds, run locally or on Ray, with aggregate reports.

A study (``marlax/studies/*.yaml``, see :mod:`marlax.studies.spec`) names its
runs, seeds, budgets, evaluation protocol and report; :mod:`marlax.studies.plan`
turns it into jobs, :mod:`marlax.studies.study` runs them with an executor
(:mod:`marlax.studies.local` or :mod:`marlax.studies.ray_executor`) into a study
directory (:mod:`marlax.experiment.studydir`), and :mod:`marlax.analysis.report`
writes the report. :mod:`marlax.studies.cli` holds the ``reproduce``, ``sweep``
and ``report`` commands.
"""
