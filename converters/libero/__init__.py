"""LIBERO (robomimic-style HDF5, one file per task) -> one store dataset per suite."""
