"""``wais eval`` given poses that are none (NaN or infinite positions, a NaN or zero
quaternion), in the reference or in the run: one line naming which recording and what (issue
15; it said "a NaN or a zero quaternion" when the positions were NaN)."""

import numpy as np
import pytest

from tests.faults import odom, trajectory_bag
from wais_ros.tools.cli.main import main


@pytest.mark.parametrize("which", ["reference", "run"])
@pytest.mark.parametrize(
    "position, quaternion, said",
    [
        ([np.nan, 0.0, 0.0], None, "1 with NaN or infinite positions"),
        ([0.0, np.inf, 0.0], None, "1 with NaN or infinite positions"),
        (None, [np.nan, 0.0, 0.0, 1.0], "1 with a NaN or infinite quaternion"),
        (None, [0.0, 0.0, 0.0, 0.0], "1 with a zero quaternion"),
    ],
)
def test_broken_poses_are_one_line_naming_the_recording_and_what(
    tmp_path, capsys, which, position, quaternion, said
):
    broken = {"position": position, "quaternion": quaternion}
    run = trajectory_bag(tmp_path / "run", "/wais/odometry", **(broken if which == "run" else {}))
    reference = trajectory_bag(
        tmp_path / "ref", "/ground_truth", **(broken if which != "run" else {})
    )
    assert main(["eval", str(run), "--reference", str(reference)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    topic = "/wais/odometry" if which == "run" else "/ground_truth"
    path = run if which == "run" else reference
    assert f"{which} {path}: of its 100 {topic} poses, {said} (the first at {odom(50)[0]}" in err
    assert "quaternion" not in err if position is not None else "positions" not in err
