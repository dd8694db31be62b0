"""Channels to matrices, world matrices through a hierarchy, and the Rig's binding (PLAYBACK.md §2-3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from madview.anim.pose import Rig, depth_levels, local_matrices, world_matrices
from madview.formats import mad as mad_fmt
from madview.formats.mad import MadAnimation, MadFile, MadTrack

F32 = np.float32


def Rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rodrigues(axis, t):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K


def ch(x=0.0, y=0.0, z=0.0, h=0.0, p=0.0, b=0.0):
    return np.array([x, y, z, h, p, b], F32)


def test_identity_and_shape():
    M = local_matrices(ch())
    assert M.shape == (4, 4) and M.dtype == np.float32
    assert np.array_equal(M, np.eye(4, dtype=F32))
    assert local_matrices(np.zeros((3, 5, 6))).shape == (3, 5, 4, 4)


def test_heading_alone_is_rx_of_minus_h():
    h = 0.3
    c, s = math.cos(h), math.sin(h)
    want = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])  # Rx(-0.3) written out
    assert np.allclose(local_matrices(ch(h=h))[:3, :3], want, atol=1e-6)
    # quarter turn: y -> -z, z -> y
    assert np.allclose(
        local_matrices(ch(h=math.pi / 2))[:3, :3], [[1, 0, 0], [0, 0, 1], [0, -1, 0]], atol=1e-6
    )


def test_pitch_alone_is_rz_of_p():
    p = 0.7
    c, s = math.cos(p), math.sin(p)
    want = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert np.allclose(local_matrices(ch(p=p))[:3, :3], want, atol=1e-6)
    assert np.allclose(
        local_matrices(ch(p=math.pi / 2))[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-6
    )


def test_bank_alone_is_ry_of_minus_b():
    b = -1.1
    c, s = math.cos(b), math.sin(b)
    want = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # Ry(+1.1)
    assert np.allclose(local_matrices(ch(b=b))[:3, :3], want, atol=1e-6)
    assert np.allclose(
        local_matrices(ch(b=math.pi / 2))[:3, :3], [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-6
    )


def test_combined_order_rx_rz_ry():
    h, p, b = 0.4, -0.9, 1.3
    want = Rx(-h) @ Rz(p) @ Ry(-b)
    got = local_matrices(ch(h=h, p=p, b=b))[:3, :3]
    assert np.allclose(got, want, atol=1e-6)
    # not the other orders
    assert not np.allclose(got, Ry(-b) @ Rz(p) @ Rx(-h), atol=1e-3)
    # the game's description: rotate about x by -h, then about the CURRENT z column by p, then
    # about the CURRENT y column by -b
    R = rodrigues([1, 0, 0], -h)
    R = rodrigues(R[:, 2], p) @ R
    R = rodrigues(R[:, 1], -b) @ R
    assert np.allclose(got, R, atol=1e-6)
    # all three at once, a literal: h = p = b = pi/2
    q = math.pi / 2
    lit = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)  # Rx(-q) Rz(q) Ry(-q) multiplied by hand
    assert np.allclose(local_matrices(ch(h=q, p=q, b=q))[:3, :3], lit, atol=1e-6)


def test_rotations_are_orthonormal_batch():
    rng = np.random.default_rng(2)
    c = rng.uniform(-4, 4, (50, 6)).astype(F32)
    M = local_matrices(c)
    R = M[:, :3, :3].astype(float)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-5)
    assert np.allclose(np.linalg.det(R), 1, atol=1e-5)
    for i in range(50):
        h, p, b = c[i, 3:].astype(float)
        assert np.allclose(R[i], Rx(-h) @ Rz(p) @ Ry(-b), atol=2e-6)


def test_translation_axis_swap():
    M = local_matrices(ch(x=1, y=2, z=3))
    assert list(M[:3, 3]) == [2.0, 3.0, -1.0]
    assert list(M[3]) == [0, 0, 0, 1]
    # rotation does not touch the translation
    M = local_matrices(ch(x=-4, y=0.5, z=7, h=1, p=2, b=3))
    assert list(M[:3, 3]) == [0.5, 7.0, 4.0]


def trs(t, R=None):
    M = np.eye(4, dtype=F32)
    if R is not None:
        M[:3, :3] = R
    M[:3, 3] = t
    return M


def test_world_through_three_levels():
    A = trs([1, 2, 3])
    B = trs([0, 1, 0], Rz(math.pi / 2))
    C = trs([1, 0, 0])
    world = world_matrices([-1, 0, 1], np.stack([A, B, C]))
    # origin of C: C -> (1,0,0); B rotates it to (0,1,0) and adds (0,1,0) -> (0,2,0); A adds (1,2,3)
    assert np.allclose(world[2, :3, 3], [1, 4, 3], atol=1e-6)
    assert np.allclose(world[1, :3, 3], [1, 3, 3], atol=1e-6)
    assert np.array_equal(world[0], A)
    # C's x axis points along +y in the world
    assert np.allclose(world[2, :3, 0], [0, 1, 0], atol=1e-6)
    assert np.allclose(world[2], A @ B @ C, atol=1e-6)


def test_world_batched_and_branching():
    rng = np.random.default_rng(4)
    parents = [-1, 0, 1, 1, 0, -1, 5, 6]
    local = local_matrices(rng.uniform(-1, 1, (3, 8, 6)).astype(F32))
    world = world_matrices(parents, local)
    assert world.shape == (3, 8, 4, 4)
    for n in range(3):
        for i in range(8):
            chain = []
            j = i
            while j >= 0:
                chain.append(j)
                j = parents[j]
            want = np.eye(4)
            for j in reversed(chain):
                want = want @ local[n, j]
            assert np.allclose(world[n, i], want, atol=1e-5)


def test_depth_levels_and_bad_parents():
    lv = depth_levels([-1, 0, 1, 1, 0, -1, 5])
    assert [list(c) for c, _ in lv] == [[1, 4, 6], [2, 3]]
    assert [list(p) for _, p in lv] == [[0, 0, 5], [1, 1]]
    # not preorder: still right
    local = np.stack([trs([1, 0, 0]), trs([0, 1, 0]), trs([0, 0, 1])])
    world = world_matrices([2, -1, 1], local)  # 1 is the root, 2 its child, 0 the grandchild
    assert np.allclose(world[0, :3, 3], [1, 1, 1])
    with pytest.raises(ValueError):
        depth_levels([1, 0])
    with pytest.raises(ValueError):
        depth_levels([-1, 5])


# ------------------------------------------------------------------------------------ Rig
def make_mad():
    return mad_fmt.build(
        [("Open", 0, 10), ("Spin", 12, 20, 1)],
        [
            {
                "name": "Arm",
                "frames": [0, 10],
                "values": [[1, 2, 3, 0, 0, 0], [1, 2, 3, 0, 0, 0]],
                "animations": ["Open"],
            },
            {
                "name": "Dish",
                "frames": [0, 10, 12, 20],
                "values": [[0, 0, 0, 0, 0, 0]] * 2 + [[0, 0, 0, 0, 0.5, 0], [0, 0, 0, 0, 1.5, 0]],
                "animations": ["Spin"],
            },
            {"name": "arm", "frames": [0, 10], "values": [[9, 9, 9, 0, 0, 0]] * 2},  # wrong case
        ],
    )


REST = np.stack(
    [
        trs([5, 0, 0]) * np.array([[2, 2, 2, 1]] * 4, F32).T,  # a scaled rest matrix for Arm
        trs([0, 0, 1]),
        trs([0, 7, 0]),
    ]
).astype(F32)


def test_rig_binding_is_exact_and_case_sensitive():
    rig = Rig(make_mad(), ["Arm", "Dish", "Hull"], [-1, 0, -1], REST)
    assert list(rig.object_track) == [0, 1, -1]
    # one owner per fact: the loader reports the unbound track (TRACK_UNBOUND), the rig says nothing
    assert rig.findings == []


def test_rig_pose_replaces_rest_and_keeps_others():
    rig = Rig(make_mad(), ["Arm", "Dish", "Hull"], [-1, 0, -1], REST)
    pose = rig.pose(0, 0.1)  # Open: Arm takes part; Dish does not (no bit 0)
    assert list(pose.animated) == [True, False, False]
    assert np.allclose(pose.local[0], trs([2, 3, -1]))  # replaced: the rest scale is gone
    assert np.array_equal(pose.local[1], REST[1]) and np.array_equal(pose.local[2], REST[2])
    assert np.allclose(pose.world[1], pose.local[0] @ REST[1])
    assert pose.anim_index == 0 and pose.findings == []
    # Spin: Dish moves, Arm keeps its rest
    pose = rig.pose(1, mad_fmt.frame_time(16, 30))
    assert list(pose.animated) == [False, True, False]
    assert np.array_equal(pose.local[0], REST[0])
    assert np.allclose(pose.world[1], REST[0] @ pose.local[1], atol=1e-6)
    # rest pose
    rp = rig.rest_pose()
    assert not rp.animated.any() and np.array_equal(rp.local, REST)
    assert np.allclose(rp.world[1], REST[0] @ REST[1])
    assert np.array_equal(rig.pose(None, 0.0).local, REST)


def test_rig_pose_batch_matches_single_poses():
    rig = Rig(make_mad(), ["Arm", "Dish", "Hull"], [-1, 0, -1], REST)
    taus = np.linspace(0.4, 0.66, 70)
    W = rig.pose_batch(1, taus, chunk=16)
    assert W.shape == (70, 3, 4, 4) and W.dtype == np.float32
    for i, t in enumerate(taus):
        assert np.allclose(W[i], rig.pose(1, t).world, atol=1e-6)
    assert np.array_equal(rig.pose_batch(None, taus[:2])[1], rig.rest_pose().world)


def test_rig_reports_duplicates():
    mad = MadFile(
        [MadAnimation("A", 0.0, 1.0)],
        [
            MadTrack("X", 1, np.array([-1, 0, 1, 2], F32), np.zeros((4, 3), F32), np.zeros((4, 6), F32)),
            MadTrack("X", 1, np.array([-1, 0, 1, 2], F32), np.zeros((4, 3), F32), np.ones((4, 6), F32)),
        ],
    )
    rest = np.stack([trs([0, 0, 0]), trs([0, 5, 0]), trs([3, 0, 0])])
    rig = Rig(mad, ["X", "Y", "X"], [-1, -1, 1], rest)
    by_code = {f.code: f.message for f in rig.findings}
    assert sorted(by_code) == ["ANIM_DUPLICATE_OBJECT_NAME", "ANIM_DUPLICATE_TRACK"]
    assert "moves both" in by_code["ANIM_DUPLICATE_OBJECT_NAME"]
    assert "first" not in by_code["ANIM_DUPLICATE_OBJECT_NAME"]
    # the game binds object by object: both objects named X take the FIRST track X (zeros:
    # identity local), the second track X moves nothing, Y has no track
    assert list(rig.object_track) == [0, -1, 0]
    pose = rig.pose(0, 0.5)
    assert list(pose.animated) == [True, False, True]
    assert np.allclose(pose.local[0], np.eye(4)) and np.allclose(pose.local[2], np.eye(4))
    assert np.allclose(pose.world[2], rest[1])  # under Y, which keeps its rest
    W = rig.pose_batch(0, [0.25, 0.5])
    assert np.allclose(W[1], pose.world)


def test_rig_pose_findings_for_broken_track():
    mad = MadFile(
        [MadAnimation("Go", 0.5, 1.0)],
        [MadTrack("X", 1, np.array([-1, 0, 1, 2], F32), np.zeros((4, 3), F32), np.zeros((4, 6), F32))],
    )
    rig = Rig(mad, ["X"], [-1], np.eye(4, dtype=F32)[None])
    pose = rig.pose(0, 0.75)
    assert [f.code for f in pose.findings] == ["ANIM_NO_START_KEY"]
    assert pose.findings[0].animation == "Go" and not pose.valid[0]


def test_pose_at_is_relative_to_the_start():
    rig = Rig(make_mad(), ["Arm", "Dish", "Hull"], [-1, 0, -1], REST)
    start = float(mad_fmt.frame_time(12, 30))
    assert rig.tau_at(1, 0.0) == start
    assert rig.tau_at(1, 0.1) == float(F32(F32(start) + F32(0.1)))
    assert np.array_equal(rig.pose_at(1, 0.1).world, rig.pose(1, rig.tau_at(1, 0.1)).world)
    assert not rig.pose_at(None, 0.3).animated.any()
