"""Recording and review: Rerun recordings of runs (:mod:`.rerun_log`), reviewing them
(:mod:`.review`), exports to the field's formats (:mod:`.export`) and the validating reader of a
run's output files (:mod:`.outputs`)."""
