"""TUM trajectory files (``stamp tx ty tz qx qy qz qw``), so ``evo`` can check any figure."""

from pathlib import Path

from wais_ros.core.measurements import OdometrySample
from wais_ros.core.time import ns_to_s


def write_tum(path: str | Path, samples: list[OdometrySample]) -> None:
    """One line per pose, time in seconds, in stamp order."""
    lines = []
    for s in sorted(samples, key=lambda s: s.stamp_ns):
        values = [*s.position, *s.orientation]
        lines.append(f"{ns_to_s(s.stamp_ns):.9f} " + " ".join(f"{v:.9f}" for v in values))
    Path(path).write_text("\n".join(lines) + ("\n" if lines else ""))
