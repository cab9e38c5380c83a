"""Batch re-fusion throughput: samples per second in this process (no Dask), and on a LocalCluster
of 1 and of 2 worker processes, on the synthetic NTU data set (three cameras, 100 frames a
sample, every method).

Side by side in one run: each round runs the three, in turn, on the same samples into fresh
output folders (the setups' rigs copied in, so only the samples are fused; each cluster is
started, and a sample fused in each of its workers, before the clock runs). Prints the median rate of each, the ratio of 2 workers to 1 and
of 1 worker to in process per round, where a sample's time goes (reading, fusing, measuring and
writing, against the fusion's own time), and the projected time for NTU RGB+D 120.

Run: .venv/bin/python bench/batch.py [--samples 64] [--rounds 3] [--frames 100]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
from pathlib import Path

import mvmocap as mm
from mvmocap.sim import ntu_dataset
from mvmocap.workflows import batch

NTU120_SAMPLES = 114_480 // 3  # its skeleton files, three cameras a performance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=64, help="synthetic samples (2 setups)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", type=int, default=100, help="frames per sample")
    args = parser.parse_args()
    import dask
    from distributed import Client, LocalCluster

    work = Path(tempfile.mkdtemp(prefix="mvmocap-bench-batch-"))
    per_setup = max(1, args.samples // 2)
    actions = 4
    performers = max(1, -(-per_setup // actions))
    ntu_dataset.write_synthetic(work / "ntu", setups=2, performers=performers, actions=actions, frames=args.frames,
                        missing_every=0, malformed=False)
    found = batch.find_samples(work / "ntu")
    samples = len(found)
    for setup in ("S001", "S002"):  # the setups' rigs, once
        batch.calibrate_setup(setup, [s for s in found if s.setup == setup], work / "rigs-from")

    def rig_of(sample):
        return batch.rig_path(work / "rigs-from", sample.setup)
    modes = {"in process": 0, "1 worker": 1, "2 workers": 2}
    rates = {m: [] for m in modes}
    tables = []
    for r in range(args.rounds):
        for mode, workers in modes.items():
            out = work / f"out-{r}-{workers}"
            shutil.copytree(work / "rigs-from" / "rigs", out / "rigs")
            warm = (found[0], str(work / "warm-up"), list(mm.methods()), str(rig_of(found[0])))
            if workers:  # one cluster at a time, started and warmed up (a sample fused in each worker) off the clock
                with dask.config.set(batch.QUIET_WORKERS), \
                        LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None) as cluster, \
                        Client(cluster) as client:  # as mvmocap batch starts its cluster
                    client.run(batch.process_sample, *warm)
                    table = batch.run(work / "ntu", out, client=client)
            else:
                batch.process_sample(*warm)
                table = batch.run(work / "ntu", out, workers=0)
            assert table.attrs["fused_now"] == samples and table.attrs["seconds"]["calibration"] < 0.5
            rates[mode].append(samples / table.attrs["seconds"]["samples"])
            tables.append(table)
            shutil.rmtree(out)
    med = {m: statistics.median(v) for m, v in rates.items()}

    def ratio(a, b):
        per_round = [x / y for x, y in zip(rates[a], rates[b])]
        return statistics.median(per_round), ", ".join(f"{x:.2f}" for x in per_round)

    print(f"{samples} synthetic samples x 3 cameras x {args.frames} frames, every method; {args.rounds} rounds, "
          f"medians")
    print(f"{'':<14}{'samples/s':>10}{'ms/sample':>10}  ratio (per round)")
    for mode, against, target in (("in process", None, ""), ("1 worker", "in process", ""),
                                  ("2 workers", "1 worker", "; target >= 1.8")):
        line = f"{mode:<14}{med[mode]:>10.1f}{1000 / med[mode]:>10.1f}"
        if against:
            r, rounds = ratio(mode, against)
            line += f"  x{r:.2f} of {against} ({rounds}{target})"
        print(line)
    in_process = tables[::len(modes)]
    work_s = statistics.median(float(t["seconds"].median()) for t in in_process)
    fusion_s = statistics.median(float(t["fusion_seconds"].median()) for t in in_process)
    here, one = 1 / med["in process"], 1 / med["1 worker"]
    print(f"\nper sample in process (median): {work_s * 1000:.1f} ms of work (read 3 files, associate, fuse with "
          f"7 methods, measure, write), of which the fusion itself {fusion_s * 1000:.1f} ms")
    print(f"Dask's overhead per sample (1 worker against in process): {(one - here) * 1000:+.1f} ms = "
          f"{(one - here) / here:+.1%} of the sample's time in process (target <= 10 %)")
    efficiency = ratio("2 workers", "1 worker")[0] / 2
    print(f"\nprojected for NTU RGB+D 120 ({NTU120_SAMPLES} samples at {args.frames} frames), at this machine's "
          f"{one * 1000:.0f} ms a sample on a worker and {efficiency:.0%} of linear scaling:")
    for cores in (1, 2, 8, 32, 128):
        total = NTU120_SAMPLES * one / (cores * (efficiency if cores > 1 else 1.0))
        print(f"  {cores:>4} cores: {total / 60:8.1f} min")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
