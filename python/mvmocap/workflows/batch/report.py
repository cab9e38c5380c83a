"""The batch's summary: a table a row a sample (pandas), written as a Parquet data set partitioned
by setup, and ``report.md`` with its plot ``measures.png``."""

from __future__ import annotations

import shutil
from pathlib import Path

from ..._extras import require
from ..._fileio import atomic_path, write_text_atomic

__all__ = ["table", "write_summary", "read_summary", "write_report"]


def table(rows: list[dict], methods):
    """The summary rows as a table, the columns in a fixed order and of fixed types."""
    pd = require("pandas", "the batch's summary table")

    columns = ["sample", "setup", "performer", "replication", "action", "status", "reason", "cameras", "sensors",
               "sensors_used", "persons", "frames", "calibration_residual_mm", "view_disagreement_mm",
               "views_leg_spread_mm"]
    columns += [f"{m}_{k}" for m in methods for k in ("leg_spread_mm", "distance_to_views_mm", "coverage")]
    columns += ["fusion_seconds", "seconds"]
    out = pd.DataFrame([{c: r.get(c) for c in columns} for r in rows], columns=columns)
    for c in ("performer", "replication", "action", "sensors_used", "persons", "frames"):
        out[c] = out[c].astype("Int64")
    for c in columns[columns.index("calibration_residual_mm"):]:
        out[c] = out[c].astype("float64")
    return out


def write_summary(table, path: Path) -> None:
    """The rows as a Parquet data set partitioned by setup, replaced whole (written beside, then
    swapped in)."""
    pa = require("pyarrow", "the batch's Parquet summary")
    ds = require("pyarrow.dataset", "the batch's Parquet summary")
    tmp = path.with_name(f".{path.name}.new")
    shutil.rmtree(tmp, ignore_errors=True)
    ds.write_dataset(pa.Table.from_pandas(table, preserve_index=False), tmp, format="parquet",
                     partitioning=ds.partitioning(pa.schema([("setup", pa.string())]), flavor="hive"))
    old = path.with_name(f".{path.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    shutil.rmtree(old, ignore_errors=True)


def read_summary(out):
    """The summary table a batch wrote into `out` (pandas)."""
    pd = require("pandas", "reading a batch's summary")
    table = pd.read_parquet(Path(out) / "summary")
    table["setup"] = table["setup"].astype(str)
    return table.sort_values(["setup", "sample"]).reset_index(drop=True)


def write_report(table, out: Path, methods, info: dict) -> None:
    """``report.md`` (counts, the measures' medians per method, the failed samples and why) and
    ``measures.png``. `info`: samples, done_before, fused_now, seconds."""
    ok = table[table["status"] == "ok"]
    failed = table[table["status"] == "failed"]
    lines = [f"# Batch report: {out}", "",
             f"- samples: {info['samples']} ({len(ok)} fused, {len(failed)} failed); {info['done_before']} were "
             f"done before this run, {info['fused_now']} tried now, in {info['seconds']:.1f} s",
             f"- setups: {table['setup'].nunique()}; frames fused: {int(ok['frames'].sum()) if len(ok) else 0}; "
             f"fusion time: {ok['fusion_seconds'].sum():.2f} s of {ok['seconds'].sum():.2f} s of work",
             "", "## Measures per method (median over the fused samples)", "",
             "| method | leg bone spread mm | distance to the Tracked views mm | joints fused |",
             "|---|---|---|---|",
             f"| single views | {ok['views_leg_spread_mm'].median():.1f} | | |"]
    for m in methods:
        lines.append(f"| {m} | {ok[f'{m}_leg_spread_mm'].median():.1f} | "
                     f"{ok[f'{m}_distance_to_views_mm'].median():.1f} | {ok[f'{m}_coverage'].median():.3f} |")
    lines += ["", f"Views' disagreement (median): {ok['view_disagreement_mm'].median():.1f} mm; calibration "
              f"residual (median of the samples' worst camera): {ok['calibration_residual_mm'].median():.1f} mm."]
    if len(failed):
        lines += ["", "## Failed samples", "", "| sample | reason |", "|---|---|"]
        lines += [f"| {r.sample} | {str(r.reason).replace('|', '/')} |" for r in failed.itertuples()]
    write_text_atomic(out / "report.md", "\n".join(lines) + "\n")
    _plot(ok, out / "measures.png", methods)


def _plot(ok, path: Path, methods) -> None:
    if not len(ok):
        return
    require("matplotlib", "the batch report's plot").use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, title in ((axes[0], "leg_spread_mm", "leg bone spread over time (mm)"),
                           (axes[1], "distance_to_views_mm", "distance to the Tracked views (mm)")):
        data = [ok[f"{m}_{key}"].dropna().to_numpy() for m in methods]
        labels = list(methods)
        if key == "leg_spread_mm":
            data, labels = [ok["views_leg_spread_mm"].dropna().to_numpy()] + data, ["views"] + labels
        ax.boxplot(data, tick_labels=labels)
        ax.set_title(title)
        ax.tick_params(axis="x", rotation=45)
    fig.suptitle(f"{len(ok)} samples")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
