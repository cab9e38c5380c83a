"""Seeing the output: `viewer` (multi-view skeletons in Rerun, from a recording or live) and
`picture` (static pictures of a recording's frames with matplotlib)."""
