"""The benchmark: ``python -m shakehead.bench`` (:mod:`.measure` holds the runs)."""
