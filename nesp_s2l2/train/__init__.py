"""Training: configs (:mod:`.config`), the assembled model (:mod:`.model`), the loop
(:mod:`.trainer`), metrics (:mod:`.metrics`), evaluation (:mod:`.evaluation`) and
checkpoints (:mod:`.checkpoints`)."""
