import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.state_api import (
    SceneIndex,
    check_activated,
    check_closed,
    check_contact,
    check_deactivated,
    check_inside,
    check_on_top_of,
    check_opened,
    containment,
    scene_tree,
    snapshot,
)

BOX, PLANE = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_PLANE
HINGE, SLIDE = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE


def _yaw(angle: float) -> list[float]:
    return [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]


def _new_spec() -> mujoco.MjSpec:
    """A floor plane 0.75 m below a static `part/table` whose top is at z = 0."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.worldbody.add_geom(name="floor", type=PLANE, size=[3, 3, 0.1], pos=[0, 0, -0.75])
    table = spec.worldbody.add_body(name="part/table", pos=[0, 0, -0.02])
    table.add_geom(type=BOX, size=[0.6, 0.6, 0.02])
    spec.worldbody.add_site(name="origin")
    return spec


def _free_box(spec, name, half, pos, yaw=0.0):
    body = spec.worldbody.add_body(name=name, pos=pos, quat=_yaw(yaw))
    body.add_freejoint()
    body.add_geom(type=BOX, size=half, mass=0.1)
    return body


def _open_box(spec, name, outer, height, wall, pos, yaw=0.0):
    """Floor and four walls in one body; the floor's underside is at the body origin."""
    body = spec.worldbody.add_body(name=name, pos=pos, quat=_yaw(yaw))
    hx, hy, hz = outer[0] / 2, outer[1] / 2, height / 2
    body.add_geom(type=BOX, size=[hx, hy, wall / 2], pos=[0, 0, wall / 2])
    for sign in (-1, 1):
        body.add_geom(type=BOX, size=[hx, wall / 2, hz], pos=[0, sign * (hy - wall / 2), hz])
        body.add_geom(type=BOX, size=[wall / 2, hy, hz], pos=[sign * (hx - wall / 2), 0, hz])
    return body


def _articulated():
    """Table, a cabinet with a sliding drawer and its handle, a bin with a hinged lid, lid handle and
    flag, a free red block, and a floating two-finger "robot" hand (gravity compensated)."""
    spec = _new_spec()
    cab = spec.worldbody.add_body(name="part/cab", pos=[0.3, 0.3, 0.1])
    cab.add_geom(type=BOX, size=[0.1, 0.1, 0.005], pos=[0, 0, -0.095])
    cab.add_geom(type=BOX, size=[0.005, 0.1, 0.1], pos=[-0.095, 0, 0])
    drawer = cab.add_body(name="part/cab/drawer")
    drawer.add_joint(name="part/cab/drawer_slide", type=SLIDE, axis=[1, 0, 0], range=[0, 0.2])
    drawer.add_geom(type=BOX, size=[0.08, 0.08, 0.005], pos=[0, 0, -0.05])
    handle = drawer.add_body(name="part/cab/drawer_handle", pos=[0.1, 0, 0])
    handle.add_geom(type=BOX, size=[0.01, 0.03, 0.01])
    bin_ = spec.worldbody.add_body(name="part/bin", pos=[-0.3, 0.3, 0.05])
    bin_.add_geom(type=BOX, size=[0.1, 0.1, 0.05])
    lid = bin_.add_body(name="part/bin/lid", pos=[0, 0.1, 0.05])
    lid.add_joint(name="part/bin/lid_hinge", type=HINGE, axis=[-1, 0, 0], range=[0, 2.0])
    lid.add_geom(type=BOX, size=[0.1, 0.1, 0.005], pos=[0, -0.1, 0.005])
    lid_handle = lid.add_body(name="part/bin/lid_handle", pos=[0, -0.18, 0.02])
    lid_handle.add_geom(type=BOX, size=[0.03, 0.01, 0.01])
    flag = bin_.add_body(name="part/bin/flag", pos=[0.11, 0, 0])
    flag.add_joint(name="part/bin/flag_hinge", type=HINGE, axis=[1, 0, 0], range=[0, 1.65])
    flag.add_geom(type=BOX, size=[0.005, 0.03, 0.01])
    _free_box(spec, "part/red_block", [0.02] * 3, [0, -0.2, 0.021])
    hand = spec.worldbody.add_body(name="robot/hand", pos=[0, -0.4, 0.5], gravcomp=1)
    hand.add_freejoint()
    hand.add_site(name="ee")
    hand.add_geom(type=BOX, size=[0.02, 0.05, 0.01], pos=[0, 0, 0.05])
    for side, sign in (("left", 1), ("right", -1)):
        finger = hand.add_body(name=f"robot/{side}_finger", pos=[0, sign * 0.03, 0], gravcomp=1)
        finger.add_joint(name=f"{side}_slide", type=SLIDE, axis=[0, -sign, 0], range=[0, 0.03])
        finger.add_geom(name=f"{side}_pad", type=BOX, size=[0.01, 0.005, 0.015])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _state(model, data, closed=False):
    gripper = np.array([model.geom(g).name.endswith("_pad") for g in range(model.ngeom)])
    robot = np.array([model.body(b).name.startswith("robot/") for b in model.geom_bodyid])
    site = model.site("ee").id if model.nsite > 1 else 0
    return snapshot(
        model, data, gripper_geoms=gripper, robot_geoms=robot, ee_site=site, gripper_closed=closed
    )


def _set(model, data, joint, value):
    adr = model.joint(joint).qposadr[0]
    data.qpos[adr] = value
    mujoco.mj_forward(model, data)


def _place(model, data, body, position, yaw=0.0):
    """Set the free joint of `body` to a position and a yaw about z."""
    adr = model.jnt_qposadr[model.body(body).jntadr[0]]
    data.qpos[adr : adr + 7] = [*position, *_yaw(yaw)]
    mujoco.mj_forward(model, data)


def _settle(model, data, seconds=0.5):
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)


def test_short_qualified_underscore_and_body_names_resolve_to_one_link():
    model, data = _articulated()
    state = _state(model, data)
    handle = state.link("drawer handle")
    for spelling in ("cab drawer handle", "drawer_handle", "Drawer  Handle", "part/cab/drawer_handle"):
        assert state.link(spelling) is handle
    assert (handle.name, handle.object, handle.body_id) == (
        "drawer handle",
        "cab",
        model.body("part/cab/drawer_handle").id,
    )
    assert state.link("red block").name == "red block" and state.link("red_block").object == "red block"
    assert list(state.objects) == ["table", "cab", "bin", "red block"]
    assert list(state.objects["bin"].links) == ["bin", "lid", "lid handle", "flag"]
    assert state.names()[:5] == ["table", "cab", "drawer", "cab drawer", "drawer handle"]
    assert SceneIndex.for_model(model) is SceneIndex.for_model(model)


def test_unknown_name_is_a_one_line_error_listing_the_scene():
    model, data = _articulated()
    state = _state(model, data)
    expected = (
        "unknown object or part 'blue cup'; the scene has: "
        "table, cab, drawer, drawer handle, bin, lid, lid handle, flag, red block"
    )
    with pytest.raises(ValueError) as error:
        check_contact(state, "blue cup", "table")
    assert str(error.value) == expected
    with pytest.raises(ValueError, match="unknown object or part 'robot hand'"):
        state.link("robot hand")


def test_link_name_shared_by_two_objects_resolves_only_qualified():
    spec = _new_spec()
    for obj in ("left_box", "right_box"):
        root = spec.worldbody.add_body(name=f"part/{obj}")
        root.add_body(name=f"part/{obj}/handle").add_geom(type=BOX, size=[0.01] * 3)
    model = spec.compile()
    state = _state(model, mujoco.MjData(model))
    assert state.link("left box handle").object == "left box"
    assert state.link("right_box handle").object == "right box"
    with pytest.raises(
        ValueError, match="ambiguous part 'handle'; say one of: left box handle, right box handle"
    ):
        state.link("handle")
    assert "handle" not in state.names() and "left box handle" in state.names()


def test_a_link_outside_its_objects_tree_is_rejected():
    spec = _new_spec()
    spec.worldbody.add_body(name="mount").add_body(name="part/cab/door")
    with pytest.raises(ValueError, match="body 'part/cab/door' must be a descendant of body 'part/cab'"):
        SceneIndex(spec.compile())


def test_joint_rule_own_then_ancestor_then_first_descendant_for_a_root():
    model, data = _articulated()
    _set(model, data, "part/cab/drawer_slide", 0.07)
    state = _state(model, data)
    slide = state.joint("drawer handle")  # fixed child -> the drawer's slide
    assert slide is state.joint("drawer") and slide is state.objects["cab"].joints["drawer slide"]
    assert (slide.kind, slide.low, slide.high, slide.link) == ("prismatic", 0.0, 0.2, "drawer")
    assert slide.value == pytest.approx(0.07)
    np.testing.assert_allclose(slide.axis, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(slide.position, [0.3, 0.3, 0.1], atol=1e-12)  # a slide's anchor is at q = 0
    np.testing.assert_allclose(state.link("drawer").position, [0.37, 0.3, 0.1], atol=1e-12)
    assert state.joint("lid handle").name == "lid hinge"  # nested fixed child -> the lid's hinge
    assert state.joint("bin").name == "lid hinge"  # root without a joint -> first descendant joint
    assert state.joint("flag").name == "flag hinge"
    np.testing.assert_allclose(state.joint("lid").axis, [-1, 0, 0], atol=1e-12)
    assert state.joint("cab").name == "drawer slide"
    assert state.joint("table") is None
    assert state.joint("red block") is None  # a free joint moves nothing the predicates can range over
    free = state.objects["red block"].joints["red block joint"]
    assert free.kind == "free" and free.low is None and free.value.shape == (7,)


@pytest.mark.parametrize(
    ("q", "activated", "deactivated"),
    [
        (0.19, True, False),
        (0.165, True, False),
        (0.155, False, False),
        (0.1, False, False),
        (0.035, False, True),
        (0.0, False, True),
    ],
)
def test_activated_and_deactivated_are_the_top_and_bottom_fifths_of_the_range(q, activated, deactivated):
    model, data = _articulated()
    _set(model, data, "part/cab/drawer_slide", q)
    state = _state(model, data)
    assert check_activated(state, "drawer handle") is activated
    assert check_opened(state, "cab drawer") is activated
    assert check_deactivated(state, "drawer") is deactivated
    assert check_closed(state, "drawer_handle") is deactivated


def test_activation_of_a_root_follows_its_first_descendant_joint_and_a_jointless_part_is_an_error():
    model, data = _articulated()
    _set(model, data, "part/bin/lid_hinge", 1.7)
    state = _state(model, data)
    assert check_opened(state, "bin") and check_opened(state, "lid handle") and not check_closed(state, "bin")
    assert check_closed(state, "flag")
    with pytest.raises(ValueError, match="part 'table' has no joint; parts with joints: cab, drawer"):
        check_activated(state, "table")


def test_block_resting_on_table_contact_normals_point_from_self_to_other():
    model, data = _articulated()
    _settle(model, data)
    state = _state(model, data)
    on_table = [c for c in state.link("table").contacts if c.other_object == "red block"]
    on_block = [c for c in state.link("red block").contacts if c.other_link == "table"]
    assert len(on_table) >= 4 and len(on_block) == len(on_table)
    for contact in on_table:
        np.testing.assert_allclose(contact.normal, [0, 0, 1], atol=1e-6)
        assert (contact.self_link, contact.other_link) == ("table", "red block")
    for contact in on_block:
        np.testing.assert_allclose(contact.normal, [0, 0, -1], atol=1e-6)
    assert check_contact(state, "red block", "table") and check_contact(state, "table", "red block")
    assert not check_contact(state, "red block", "cab")
    assert check_on_top_of(state, "red block", "table")
    assert not check_on_top_of(state, "table", "red block")
    assert not check_on_top_of(state, "red block", "cab")  # no contact at all


def test_side_contact_is_contact_but_not_on_top_and_the_floor_is_world():
    model, data = _articulated()
    # against the bin's +x face (x = -0.2), 1 mm deep, resting on the table
    _place(model, data, "part/red_block", [-0.2 + 0.019, 0.36, 0.0199])
    state = _state(model, data)
    assert check_contact(state, "red block", "bin") and not check_on_top_of(state, "red block", "bin")
    side = [c for c in state.link("red block").contacts if c.other_object == "bin"]
    np.testing.assert_allclose(side[0].normal, [-1, 0, 0], atol=1e-6)  # from the block toward the bin
    assert check_on_top_of(state, "red block", "table")
    _place(model, data, "part/red_block", [0.8, 0.0, -0.75 + 0.0199])  # on the floor
    state = _state(model, data)
    assert check_on_top_of(state, "red block", "world") and check_contact(state, "world", "red block")
    assert not check_contact(state, "red block", "table")


def _hand_around(model, data, center, squeeze):
    _place(model, data, "robot/hand", center)
    for side in ("left", "right"):
        _set(model, data, f"{side}_slide", squeeze)


def test_grasped_needs_a_closed_gripper_touching_an_object_with_a_free_root():
    model, data = _articulated()
    block = data.xpos[model.body("part/red_block").id].copy()
    _hand_around(model, data, block, 0.006)  # pads 1 mm into the block
    held = _state(model, data, closed=True)
    assert held.grasped == frozenset({"red block"})
    assert check_contact(held, "red block", "robot") and check_contact(held, "robot", "red block")
    labels = {(c.other_object, c.other_link) for c in held.link("red block").contacts}
    assert {("robot", "left_finger"), ("robot", "right_finger")} <= labels
    assert _state(model, data, closed=False).grasped == frozenset()
    _hand_around(model, data, block, 0.0)  # open: 5 mm gap each side
    assert _state(model, data, closed=True).grasped == frozenset()
    handle = data.xpos[model.body("part/cab/drawer_handle").id].copy()
    _hand_around(model, data, handle, 0.0)  # the handle is 6 cm wide: the pads overlap it by 5 mm
    fixed = _state(model, data, closed=True)
    assert check_contact(fixed, "drawer handle", "robot") and fixed.grasped == frozenset()


def test_aabb_of_a_rotated_box_covers_its_own_geoms_only():
    spec = _new_spec()
    yaw = np.pi / 6
    slab = spec.worldbody.add_body(name="part/slab", pos=[0.1, 0.2, 0.3], quat=_yaw(yaw))
    slab.add_geom(type=BOX, size=[0.1, 0.05, 0.02], pos=[0.05, 0, 0])
    slab.add_body(name="part/slab/far", pos=[1, 0, 0]).add_geom(type=BOX, size=[0.01] * 3)
    slab.add_body(name="part/slab/empty", pos=[0, 0, 0.5])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    state = _state(model, data)
    c, s = np.cos(yaw), np.sin(yaw)
    center = np.array([0.1 + 0.05 * c, 0.2 + 0.05 * s, 0.3])
    half = np.array([0.1 * c + 0.05 * s, 0.1 * s + 0.05 * c, 0.02])
    lo, hi = state.link("slab").aabb
    np.testing.assert_allclose(lo, center - half, atol=1e-9)
    np.testing.assert_allclose(hi, center + half, atol=1e-9)
    np.testing.assert_allclose(
        state.link("slab").local_aabb, [[-0.05, -0.05, -0.02], [0.15, 0.05, 0.02]], atol=1e-9
    )
    empty = state.link("empty")
    np.testing.assert_allclose(empty.aabb, [empty.position, empty.position])
    np.testing.assert_allclose(empty.position, [0.1, 0.2, 0.8], atol=1e-12)


def test_velocity_is_linear_at_the_body_origin_then_angular():
    model, data = _articulated()
    adr = model.body("part/red_block").dofadr[0]
    data.qvel[adr : adr + 6] = [0.1, -0.2, 0.3, 1.0, 2.0, -0.5]
    data.qvel[model.joint("part/bin/lid_hinge").dofadr[0]] = 0.7
    mujoco.mj_forward(model, data)
    state = _state(model, data)
    for name in ("red block", "lid handle", "drawer"):
        link = state.link(name)
        expected = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, link.body_id, expected, 0)
        np.testing.assert_allclose(link.velocity, np.r_[expected[3:], expected[:3]], atol=1e-12)
    assert np.linalg.norm(state.link("lid handle").velocity[:3]) > 0.05


def _read_all(state):
    """Every value a snapshot builds on first use, as plain lists."""
    links = [state.link(n) for n in ("table", "red block", "drawer", "lid handle")]
    joints = [state.joint("drawer"), state.joint("lid"), state.objects["red block"].joints["red block joint"]]
    return {
        "links": [
            (link.position.tolist(), link.velocity.tolist(), np.r_[*link.aabb, *link.local_aabb].tolist())
            for link in links
        ],
        "joints": [np.atleast_1d(j.value).tolist() + j.axis.tolist() + j.position.tolist() for j in joints],
        "contacts": [(c.other_link, c.position.tolist(), c.normal.tolist()) for c in links[1].contacts],
        "checks": (
            check_on_top_of(state, "red block", "table"),
            check_activated(state, "drawer"),
            containment(state, "red block", "table"),
        ),
    }


def test_a_snapshot_read_after_the_simulation_moved_on_shows_its_own_instant():
    model, data = _articulated()
    _settle(model, data)
    before = _read_all(_state(model, data))
    unread = _state(model, data)  # nothing of it is read until the scene has changed
    _set(model, data, "part/cab/drawer_slide", 0.19)
    _place(model, data, "part/red_block", [0.2, -0.1, 0.3])
    data.qvel[model.body("part/red_block").dofadr[0]] = 0.5
    mujoco.mj_forward(model, data)
    assert _read_all(unread) == before
    after = _read_all(_state(model, data))
    assert after["checks"][:2] == (False, True) and before["checks"][:2] == (True, False)
    assert after["contacts"] == [] and after["links"][1] != before["links"][1]
    for array in (unread.link("drawer").position, unread.joint("lid").axis, unread.link("table").aabb[0]):
        assert not array.flags.writeable


def test_local_boxes_follow_a_geom_aabb_swapped_after_compiling():
    model, data = _articulated()
    geom = model.body("part/red_block").geomadr[0]
    old = _state(model, data)
    saved = model.geom_aabb[geom].copy()
    model.geom_aabb[geom, 3:] *= 2  # a scene may swap a geom's box, as the transport toys do
    grown = _state(model, data)
    np.testing.assert_allclose(grown.link("red block").local_aabb, [[-0.04] * 3, [0.04] * 3], atol=1e-12)
    np.testing.assert_allclose(old.link("red block").local_aabb, [[-0.02] * 3, [0.02] * 3], atol=1e-12)
    model.geom_aabb[geom] = saved
    np.testing.assert_allclose(
        _state(model, data).link("red block").aabb[1] - data.xpos[model.body("part/red_block").id],
        [0.02] * 3,
        atol=1e-12,
    )


def _containers():
    """A 16x16x8 cm open box, a 0.25 m tall mailbox shell and the same box yawed 36°, on the table."""
    spec = _new_spec()
    _open_box(spec, "part/box", (0.16, 0.16), 0.08, 0.01, [0.0, 0.0, 0.0])
    _open_box(spec, "part/mailbox", (0.256, 0.14), 0.25, 0.016, [0.0, 0.35, 0.0])
    _open_box(spec, "part/yawed_box", (0.16, 0.16), 0.08, 0.01, [0.0, -0.35, 0.0], yaw=np.pi / 5)
    _free_box(spec, "part/block", [0.02] * 3, [0.4, 0.4, 0.021])
    _free_box(spec, "part/package", [0.065, 0.026, 0.1], [0.4, -0.4, 0.101])  # 0.2 m tall slab
    model = spec.compile()
    return model, mujoco.MjData(model)


@pytest.mark.parametrize(
    ("what", "pose", "container", "inside"),
    [
        ("block", [0.01, 0.02, 0.04, 0], "box", True),  # drops onto the box floor
        ("package", [0.0, 0.35, 0.12, 0.4], "mailbox", True),  # stands inside, yawed 0.4 rad
        ("block", [0.101, 0.0, 0.021, 0], "box", False),  # on the table, touching the box's +x wall
        ("package", [0.0, 0.45, 0.101, 0], "mailbox", False),  # on the table against the mailbox's back
        (
            "block",
            [0.101 * np.cos(np.pi / 5), -0.35 + 0.101 * np.sin(np.pi / 5), 0.021, np.pi / 5],
            "yawed box",
            False,
        ),
        ("block", [0.0, -0.35, 0.04, 0.3], "yawed box", True),
    ],
)
def test_inside_separates_resting_in_from_resting_beside(what, pose, container, inside):
    model, data = _containers()
    _place(model, data, f"part/{what}", pose[:3], pose[3])
    _settle(model, data, 1.0)
    state = _state(model, data)
    assert check_inside(state, what, container) is inside, containment(state, what, container)
    assert not check_inside(state, what, "mailbox" if container != "mailbox" else "box")


def test_a_tall_object_in_a_shallow_box_is_inside_by_the_codes_threshold_not_the_papers():
    model, data = _containers()
    _place(model, data, "part/package", [0.0, 0.0, 0.111])  # 0.2 m slab standing on the 8 cm box's floor
    _settle(model, data, 1.0)
    state = _state(model, data)
    assert containment(state, "package", "box") == pytest.approx((0.08 - 0.01) / 0.2, abs=0.01)
    assert check_inside(state, "package", "box") and not check_inside(state, "package", "box", threshold=0.75)


def test_beside_a_yawed_box_its_world_aabb_would_say_inside():
    model, data = _containers()
    c, s = np.cos(np.pi / 5), np.sin(np.pi / 5)
    _place(model, data, "part/block", [0.101 * c, -0.35 + 0.101 * s, 0.0199], np.pi / 5)
    state = _state(model, data)
    (lo_a, hi_a), (lo_b, hi_b) = state.link("block").aabb, state.link("yawed box").aabb
    world_ratio = np.prod(np.clip(np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b), 0, None)) / np.prod(
        hi_a - lo_a
    )
    assert world_ratio > 0.9 and containment(state, "block", "yawed box") < 0.01


def test_scene_tree_lists_objects_then_links_by_depth():
    model, data = _articulated()
    state = _state(model, data)
    assert scene_tree(state, line_prefix="# ") == (
        "# - table\n"
        "# - cab\n"
        "#    + drawer\n"
        "#       + drawer handle\n"
        "# - bin\n"
        "#    + lid\n"
        "#       + lid handle\n"
        "#    + flag\n"
        "# - red block"
    )
    assert scene_tree(state, object_bullet=" -", link_bullet=" +", indent="  ").splitlines()[2:4] == [
        "   + drawer",
        "     + drawer handle",
    ]


def test_bad_masks_and_sites_are_one_line_errors():
    model, data = _articulated()
    ok = np.zeros(model.ngeom, dtype=bool)
    with pytest.raises(
        ValueError, match=rf"gripper_geoms must be a bool array of shape \({model.ngeom},\), not"
    ):
        snapshot(model, data, gripper_geoms=np.zeros(3), robot_geoms=ok, ee_site=0, gripper_closed=True)
    with pytest.raises(ValueError, match="ee_site must be a site id"):
        snapshot(model, data, gripper_geoms=ok, robot_geoms=ok, ee_site=99, gripper_closed=True)
