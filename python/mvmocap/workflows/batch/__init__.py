"""Batch re-fusion of whole data sets: every sample fused with every method and measured, one task a
sample on Dask (``dask.distributed``), a LocalCluster by default or an existing cluster.

Layouts (`samples`):

- ``ntu``: a folder (searched recursively) of NTU RGB+D ``S###C###P###R###A###.skeleton`` files.
  A sample is the files that differ only in the camera. Each setup's cameras are calibrated once,
  from the skeletons of many of its samples pooled (RANSAC), into its most common camera's frame,
  and that rig serves every sample of the setup (``calibrate_per="take"``: each sample calibrated
  from its own frames; `setups`). A sample with a camera missing is fused from the cameras it has.
- ``recordings``: a folder tree of our ``.rec`` server recordings, each with its rig beside it
  (``<name>.rig.json`` or ``rig.json``) or else its setup calibrated from its recordings'
  skeletons and, where the folder holds them (``cloud-<sensor id>.pcd``), the sensors' depth
  clouds; optionally its profile (``<name>.profile.json`` or ``profile.json``). A sample is a
  recording; its setup, the folder it is in.

Per sample (`mvmocap.fusion.takes.fuse_sample`), the bodies the sensors saw are associated across
them (a body's track in one sensor joins another sensor's whose centre stays within 0.35 m of it),
each person is fused with every method, with the profile given or else one measured from all its
views pooled, and measured without ground truth: the leg bones' spread over time, the fused joints'
distance to the Tracked views, the fraction of joints fused; and per sample how far the views lie
apart.

Outputs in ``out``: ``samples/<setup>/<sample>.npz`` (per method: positions (F, P, N, 3),
states (F, P, N), confidence (F, P, N)) and ``.json`` (its summary row), ``rigs/`` (per setup,
with the fit of every camera), ``summary/`` (a Parquet data set of the rows, partitioned by
setup), ``report.md`` and ``measures.png`` (`report`). Every file is written atomically. A sample
whose outputs are there and whole is not fused again, so a killed batch restarts where it stopped;
a sample that fails is recorded with its reason (and not retried unless ``retry_failed``).
Where the tasks run: `executors`.
"""

from ...fusion.takes import fuse_sample
from .executors import QUIET_WORKERS
from .pipeline import process_sample, run
from .report import read_summary
from .samples import CLOUD_NAME, LAYOUTS, Sample, clouds_beside, find_samples, read_tracks, rig_beside
from .setups import CALIBRATE_PER, calibrate_setup, rig_path

__all__ = ["LAYOUTS", "CLOUD_NAME", "CALIBRATE_PER", "QUIET_WORKERS", "Sample", "find_samples", "read_tracks",
           "rig_beside", "clouds_beside",
           "calibrate_setup", "rig_path", "fuse_sample", "process_sample", "run", "read_summary"]
