"""Experiments: files in, results out.

The shared TOML validator (:mod:`~jaxnav.experiments.config`); scenario and study
files (:mod:`~jaxnav.experiments.scenario`, :mod:`~jaxnav.experiments.study`, both
parsed without jax); resumable sweeps (:mod:`~jaxnav.experiments.sweep`); records
of how results were made (:mod:`~jaxnav.experiments.records`); result tables
(:mod:`~jaxnav.experiments.tables`); the seeded random suite
(:mod:`~jaxnav.experiments.random_suite`); the paper reproduction, ``jaxnav
reproduce`` (:mod:`~jaxnav.experiments.paper`); and gradient tuning, ``jaxnav tune``
(the study file, parsed without jax: :mod:`~jaxnav.experiments.tune_study`; the
runner: :mod:`~jaxnav.experiments.tuning`).
"""
