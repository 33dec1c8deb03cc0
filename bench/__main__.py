"""Run every benchmark module in turn and print one report."""

import importlib
import sys
import time

#: Benchmark modules under ``bench``, in report order (real captures first); each has
#: ``main() -> int``.
MODULES: list[str] = [
    "mutrack",
    "sim",
    "csi",
    "bearings",
    "graph",
    "pipeline",
    "live",
    "uwb",
    "uwb_cir",
    "soak",
]


def main() -> int:
    failed = []
    for name in MODULES:
        print(f"\n=== bench.{name} ===", flush=True)
        start = time.perf_counter()
        status = importlib.import_module(f"bench.{name}").main()
        print(f"(bench.{name}: {time.perf_counter() - start:.1f} s)", flush=True)
        if status:
            failed.append(name)
    if failed:
        print(f"\ntargets missed in: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
