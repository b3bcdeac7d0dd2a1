"""Synthetic polarized multi-view datasets with Mitsuba 3 (``nesp-datagen``).

Everything in the project that imports Mitsuba lives here, and only inside functions, so
importing these modules does not load Mitsuba:

- :mod:`data_gen.config`  — YAML → typed pydantic schemas (``load_dataset_config``,
  ``ConfigError``; the material, emitter and shape specs in :mod:`data_gen.config_specs`);
- :mod:`data_gen.cameras` — placements → OpenGL camera-to-world poses, world pose, roll;
- :mod:`data_gen.variant` — Mitsuba variant choice (LLVM probed in a subprocess, scalar fallback);
- :mod:`data_gen.scene`   — config → Mitsuba scene dict, content bounding box;
- :mod:`data_gen.render`  — ``ViewRenderer``: one loaded scene, sensor moved per view;
- :mod:`data_gen.dataset` — ``generate``: the render loop and the dataset writer;
- :mod:`data_gen.cli`     — the ``nesp-datagen`` command.

Datasets are read back without Mitsuba by :func:`nesp_s2l2.data.load_dataset`.
"""
