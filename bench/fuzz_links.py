"""The long fuzzing campaign, by hand: millions of mutated frames through both links.

The same harness as CI (``tests/fuzzing.py``), in chunks of ``--chunk`` frames, each chunk with
its own seed (``--seed`` + chunk number), spread over the links as ``--links`` says. A failure
prints the link, the seed and the frame's bytes; ``tests.fuzzing.LINKS[link](chunk, seed)``
replays it. Run it at low priority on a shared machine:

    nice -n 19 python bench/fuzz_links.py --frames 10000000 [--max-minutes 25]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tqdm import tqdm

from tests import fuzzing as F

# share of the frames per link, about even in frames (the GCS path costs twice the tether's)
RUNS = {
    "gcs-signed": ("gcs", {"signing": True}),
    "gcs-allow-list": ("gcs", {"signing": False}),
    "topside": ("topside", {}),
    "firmware": ("firmware", {}),
}
SHARES = {"gcs-signed": 0.2, "gcs-allow-list": 0.13, "topside": 0.34, "firmware": 0.33}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000_000, help="frames in all (default: 10^7)")
    parser.add_argument("--chunk", type=int, default=100_000, help="frames per seed (default: 100000)")
    parser.add_argument("--seed", type=int, default=1000, help="first seed (default: 1000)")
    parser.add_argument("--links", default=",".join(RUNS), help=f"comma-separated, of {', '.join(RUNS)}")
    parser.add_argument("--max-minutes", type=float, default=None, help="stop after this much wall time")
    args = parser.parse_args()
    links = [name for name in args.links.split(",") if name]
    unknown = sorted(set(links) - set(RUNS))
    if unknown:
        parser.error(f"--links: unknown {unknown}; expected some of {', '.join(RUNS)}")
    total_share = sum(SHARES[n] for n in links)
    per_link = [
        [(name, size) for size in F.chunks(round(args.frames * SHARES[name] / total_share), args.chunk)]
        for name in links
    ]
    # round-robin over the links, so a campaign cut short has still covered every one of them
    plan = [p for row in itertools.zip_longest(*per_link) for p in row if p is not None]
    deadline = None if args.max_minutes is None else time.monotonic() + 60.0 * args.max_minutes
    done: dict[str, F.FuzzStats] = {name: F.FuzzStats() for name in links}
    t0, cpu0 = time.monotonic(), time.process_time()
    failure = None
    with tqdm(total=sum(n for _, n in plan), unit="frame", unit_scale=True, smoothing=0.05) as bar:
        for k, (name, size) in enumerate(plan):
            if deadline is not None and time.monotonic() > deadline:
                break
            link, kwargs = RUNS[name]
            seed = args.seed + k
            bar.set_postfix_str(f"{name} seed {seed}")
            try:
                st = F.LINKS[link](size, seed, progress=bar.update, **kwargs)
            except F.FuzzFailure as exc:
                failure = f"{name}: {exc}"
                break
            bar.update(size - size // 1000 * 1000)
            acc = done[name]
            acc.frames += st.frames
            acc.decoded += st.decoded
            acc.changes += st.changes
            acc.steps += st.steps
            for m, c in st.by_mutation.items():
                acc.by_mutation[m] = acc.by_mutation.get(m, 0) + c
    wall, cpu = time.monotonic() - t0, time.process_time() - cpu0
    print(f"{'link':<16} {'frames':>11} {'decoded':>11} {'changes':>9} {'steps':>9}")
    for name, st in done.items():
        print(f"{name:<16} {st.frames:>11,} {st.decoded:>11,} {st.changes:>9,} {st.steps:>9,}")
    frames = sum(st.frames for st in done.values())
    per_frame_us = 1e6 * cpu / max(frames, 1)
    print(f"total {frames:,} frames in {wall:.0f} s wall, {cpu:.0f} s CPU ({per_frame_us:.0f} µs/frame)")
    if failure is not None:
        print(f"FAILED {failure}")
        return 1
    print("no exception, no refused state change, outputs in range")
    return 0


if __name__ == "__main__":
    sys.exit(main())
