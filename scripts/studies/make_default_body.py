"""Write the built-in standing body ``ldp_core/assets/default_body.bvh`` from the data.

The body is frame 0 of the first training-split single-person trial (split.json order),
turned so that it faces exactly +x (heading from the hips, ``physics.frames``) and moved so
that the hip is at x = y = 0. Usage: ``python scripts/studies/make_default_body.py [--data DIR]``.
"""

from __future__ import annotations

import argparse
import math

from ldp_core.bvh import write_bvh
from ldp_core.data import add_data_argument, load_trials
from ldp_core.kinematics import motion_positions
from ldp_core.physics.frames import heading_from_pose
from ldp_core.scene import DEFAULT_BODY, place_pose


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    args = parser.parse_args()
    trial = load_trials(args.data, "single", "train")[0]
    motion = trial.motions[0]
    psi = float(heading_from_pose(motion_positions(motion)[0]))
    body = place_pose(motion, -math.degrees(psi), (0.0, 0.0))
    write_bvh(DEFAULT_BODY, body)
    pos = motion_positions(body)[0]
    print(
        f"{DEFAULT_BODY}: from {trial.name} frame 0, turned by {-math.degrees(psi):.2f} deg; "
        f"head joint {pos[5, 2]:.3f} m, heading now {math.degrees(heading_from_pose(pos)):.4f} deg"
    )  # noqa: E501


if __name__ == "__main__":
    main()
