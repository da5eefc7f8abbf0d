"""BVH reading/writing of the FZJ hierarchy: round trips and clear errors."""

import re

import numpy as np
import pytest

from ldp_core.bvh import Motion, read_bvh, write_bvh
from ldp_core.errors import DataError, SceneError, SkeletonMismatchError
from ldp_core.kinematics import motion_positions
from ldp_core.skeleton import DT, NUM_JOINTS

from ._synthetic import random_motion


@pytest.fixture
def synthetic_file(tmp_path):
    """A synthetic motion and the path of its BVH file."""
    motion = random_motion(np.random.default_rng(7), frames=6)
    path = tmp_path / "synthetic.bvh"
    write_bvh(path, motion)
    return motion, path


def _edit(path, old, new, count=1):
    text = path.read_bytes().decode("ascii")
    assert old in text
    path.write_bytes(text.replace(old, new, count).encode("ascii"))


def test_synthetic_round_trip_reproduces_positions(synthetic_file):
    motion, path = synthetic_file
    back = read_bvh(path)
    assert back.num_frames == 6
    assert back.frame_time == pytest.approx(DT, abs=1e-15)
    np.testing.assert_allclose(back.offsets, motion.offsets, atol=1e-9)
    error = np.abs(motion_positions(back) - motion_positions(motion)).max()
    assert error < 1e-5  # 0.01 mm


def test_written_file_follows_the_fzj_layout(synthetic_file):
    _, path = synthetic_file
    raw = path.read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n")  # CRLF only
    text = raw.decode("ascii")
    assert text.startswith("HIERARCHY\r\nROOT joint_0\r\n")
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation" in text
    assert text.count("CHANNELS 3 Zrotation Yrotation Xrotation") == NUM_JOINTS - 1
    assert text.count("End Site") == 5
    assert "Frames: 6\r\nFrame Time: 0.016667\r\n" in text
    frame_lines = text.split("Frame Time: 0.016667\r\n")[1].strip().split("\r\n")
    assert [len(line.split()) for line in frame_lines] == [3 + 3 * NUM_JOINTS] * 6
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temp file left


def test_write_creates_parent_folders(tmp_path):
    motion = random_motion(np.random.default_rng(8), frames=2)
    target = tmp_path / "a" / "b" / "c.bvh"
    write_bvh(target, motion)
    assert read_bvh(target).num_frames == 2


@pytest.mark.data
def test_real_file_round_trip(data_dir, tmp_path):
    source = data_dir / "group/row_2/3/0_X-18.bvh"
    motion = read_bvh(source)
    write_bvh(tmp_path / "copy.bvh", motion)
    back = read_bvh(tmp_path / "copy.bvh")
    assert back.num_frames == motion.num_frames
    assert np.abs(motion_positions(back) - motion_positions(motion)).max() < 1e-5
    # The root position is in mm in the file and in m in the Motion.
    first_values = source.read_text().split("Frame Time:")[1].split()[1:4]
    np.testing.assert_allclose(motion.root_positions[0], np.array(first_values, float) / 1000)


def test_renamed_joint_is_a_skeleton_mismatch(synthetic_file):
    _, path = synthetic_file
    _edit(path, "JOINT joint_7\r\n", "JOINT RightArm\r\n")
    with pytest.raises(SkeletonMismatchError, match=r"synthetic\.bvh.*joint_7.*RightArm"):
        read_bvh(path)


def test_missing_joint_is_a_skeleton_mismatch(synthetic_file):
    _, path = synthetic_file
    text = path.read_bytes().decode("ascii")
    # Cut the head (joint_5, a leaf) out of the hierarchy: its block up to its closing brace.
    block = re.search(r"(\t+)JOINT joint_5\r\n.*?\r\n\1\}\r\n", text, flags=re.S)
    path.write_bytes(text.replace(block.group(0), "").encode("ascii"))
    with pytest.raises(SkeletonMismatchError, match="expected joint joint_5.*found 'JOINT joint_6"):
        read_bvh(path)


def test_other_channel_order_is_a_skeleton_mismatch(synthetic_file):
    _, path = synthetic_file
    _edit(
        path, "CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Xrotation Yrotation Zrotation"
    )
    with pytest.raises(SkeletonMismatchError, match="CHANNELS 3 Zrotation Yrotation Xrotation"):
        read_bvh(path)


def test_extra_joint_is_a_skeleton_mismatch(synthetic_file):
    _, path = synthetic_file
    text = path.read_bytes().decode("ascii")
    extra = "\tJOINT joint_22\r\n\t{\r\n\t\tOFFSET 0 0 1\r\n"
    extra += "\t\tCHANNELS 3 Zrotation Yrotation Xrotation\r\n"
    extra += "\t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 0 0\r\n\t\t}\r\n\t}\r\n"
    path.write_bytes(text.replace("}\r\nMOTION", extra + "}\r\nMOTION").encode("ascii"))
    with pytest.raises(SkeletonMismatchError, match="no more than 22 joints"):
        read_bvh(path)


def test_missing_file_is_a_data_error(tmp_path):
    with pytest.raises(DataError, match="not found.*nothing.bvh"):
        read_bvh(tmp_path / "nothing.bvh")


def test_missing_frame_is_a_data_error(synthetic_file):
    _, path = synthetic_file
    lines = path.read_bytes().split(b"\r\n")
    path.write_bytes(b"\r\n".join(lines[:-2]) + b"\r\n")  # drop the last frame line
    with pytest.raises(DataError, match="header says 6 frames but the file has 5"):
        read_bvh(path)


def test_truncated_frame_line_is_a_data_error(synthetic_file):
    _, path = synthetic_file
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) - 200])  # cut inside the last frame line
    with pytest.raises(DataError, match="expected 69 values per frame"):
        read_bvh(path)


def test_non_numeric_values_and_empty_files_are_data_errors(synthetic_file, tmp_path):
    _, path = synthetic_file
    text = path.read_bytes().decode("ascii")
    last_value = text.rstrip().rsplit(" ", 1)[1]
    path.write_bytes((text.rstrip()[: -len(last_value)] + "nan?\r\n").encode("ascii"))
    with pytest.raises(DataError, match="not a number"):
        read_bvh(path)
    empty = tmp_path / "empty.bvh"
    empty.write_bytes(b"")
    with pytest.raises(DataError, match="ends early"):
        read_bvh(empty)


def test_motion_validates_its_arrays():
    with pytest.raises(SceneError, match="rotations"):
        Motion(np.zeros((22, 3)), np.zeros((3, 3)), np.zeros((2, 22, 3, 3)))
    with pytest.raises(SceneError, match="NaN"):
        Motion(
            np.zeros((22, 3)), np.full((1, 3), np.nan), np.broadcast_to(np.eye(3), (1, 22, 3, 3))
        )
    motion = random_motion(np.random.default_rng(9), frames=2)
    with pytest.raises(ValueError, match="read-only"):
        motion.root_positions[0, 0] = 1.0
