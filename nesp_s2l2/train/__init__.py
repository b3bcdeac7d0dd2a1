"""Training: the experiment config (:mod:`.config`), what it builds (:mod:`.experiment`), the
loop (:mod:`.trainer`) with its learning-rate schedule (:mod:`.schedule`), device choice
(:mod:`.devices`), data-parallel parts (:mod:`.data_parallel`), the measurements riding along
(:mod:`.callbacks`: the throughput probe :mod:`.throughput`, time snapshots :mod:`.snapshots`),
checkpoints (:mod:`.checkpoints`) and ``metrics.json`` (:mod:`.run_metrics`); run folders
and their identity (:mod:`.identity`, :mod:`.runs`), runs side by side (:mod:`.parallel`)."""
