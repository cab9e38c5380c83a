"""The long-running jobs behind the command line, composed from the library: `demo` (the whole
system on a motion capture clip), `calibrate` (a rig from skeleton files) and `batch` (a data set
re-fused on Dask)."""
