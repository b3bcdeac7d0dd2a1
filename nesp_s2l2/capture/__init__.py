"""The capture pipeline (``nesp-capture``): a folder of raw DoFP frames → a dataset of ours,
as nerfstudio's ``process_data/`` turns a capture into a dataset. Its stages, in order:
:mod:`~nesp_s2l2.capture.raw_folder` (scan), :mod:`~nesp_s2l2.capture.demosaic`,
:mod:`~nesp_s2l2.capture.sfm` (pycolmap), :mod:`~nesp_s2l2.capture.world` (levelling) and
:mod:`~nesp_s2l2.capture.transforms_json`; :mod:`~nesp_s2l2.capture.pipeline` runs them.
It reads with ``data/`` (DoFP demosaicing, rays, dataset types) and writes what ``data/``
loads."""
