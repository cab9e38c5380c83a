"""The long-running jobs behind the command line, composed from the library: `batch` (a data set
re-fused on Dask) and `calibrate` (a rig from skeleton files)."""
