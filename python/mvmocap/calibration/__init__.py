"""Calibration, feeding the world frame from the side: `skeleton_rig` (every sensor from the
skeletons they saw at once), `clouds` (a sensor from depth clouds by ICP, the floor) and `rig_file`
(adding a sensor to a rig file)."""
