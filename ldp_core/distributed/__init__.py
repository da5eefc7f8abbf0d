"""Crowds beyond one process: one scene split into spatial tiles on a Ray cluster.

``engine.predict_ray(scene, ...)`` (``ldp predict --engine ray``) gives the same
``Prediction`` as ``ScenePredictor.predict``; ``docs/SCALING.md`` has the design, measurements
and cost model. Modules: ``tiles`` (the floor grid, owners, halos), ``people`` (per-person
tables of the rollout's arrays), ``tile`` (one tile stepped in time order, no Ray),
``assemble`` (split and gather; all tiles in one process), ``actor`` (the Ray actor),
``cluster`` (a local loopback cluster or an existing one), ``engine`` (the driver).
Only ``cluster`` and ``engine`` import Ray, and only when called (the ``ray`` extra).
"""
