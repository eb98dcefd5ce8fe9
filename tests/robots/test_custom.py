"""Uploaded robots: validation of every input class that crashes or fools Pinocchio and Coal."""

from __future__ import annotations

import math
import os

import coal
import numpy as np
import pinocchio as pin
import pytest

from core.collision import CollisionWorld
from core.errors import InvalidRobotError, ResourceLimitError, UnknownRobotError
from core.model.robot import JointKind
from robots.build import CONVEX_TOLERANCE_M, _is_convex, build_robot
from robots.builtin import _share_dir
from robots.registry import CustomRobotSpec, RobotRegistry
from tests.robots_planar import planar_urdf


@pytest.fixture
def no_native(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if Pinocchio's URDF parser is reached."""
    def forbidden(*args, **kwargs):
        raise AssertionError("Pinocchio was called with an input that must be refused first")

    monkeypatch.setattr(pin, "buildModelFromXML", forbidden)
    monkeypatch.setattr(pin, "buildGeomFromUrdfString", forbidden)


def refused(urdf: str, **kwargs) -> InvalidRobotError:
    with pytest.raises(InvalidRobotError) as err:
        build_robot(urdf, name="test", ee_frame=kwargs.pop("ee_frame", "tip"), **kwargs)
    return err.value


def panda_mesh_bytes() -> bytes:
    path = os.path.join(_share_dir(), "example-robot-data", "robots", "panda_description",
                        "meshes", "collision", "link1.stl")
    with open(path, "rb") as f:
        return f.read()


def deep_chain(n: int) -> str:
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>'
        for i in range(n))
    return f'<robot name="deep">{links}{joints}</robot>'


class TestRefusedBeforeNativeCode:
    def test_deep_chain(self, no_native: None) -> None:
        with pytest.raises(ResourceLimitError) as err:
            build_robot(deep_chain(5000), name="deep", ee_frame="l5000")
        assert err.value.field.startswith("urdf")

    def test_deep_chain_within_link_limit(self, no_native: None) -> None:
        with pytest.raises(ResourceLimitError) as err:
            build_robot(deep_chain(100), name="deep", ee_frame="l100")
        assert "deeper" in err.value.message

    @pytest.mark.parametrize("geometry, field", [
        ('<cylinder radius="nan" length="0.02"/>', "urdf.link[base].collision[0].geometry"
                                                   ".cylinder.radius"),
        ('<cylinder radius="0.1" length="-1"/>', "urdf.link[base].collision[0].geometry"
                                                 ".cylinder.length"),
        ('<box size="0.1 0 0.1"/>', "urdf.link[base].collision[0].geometry.box.size"),
        ('<box size="0.1 inf 0.1"/>', "urdf.link[base].collision[0].geometry.box.size"),
        ('<sphere radius="0"/>', "urdf.link[base].collision[0].geometry.sphere.radius"),
        ('<sphere radius="1e9"/>', "urdf.link[base].collision[0].geometry.sphere.radius"),
    ])
    def test_bad_geometry(self, no_native: None, geometry: str, field: str) -> None:
        assert refused(planar_urdf(base_geometry=geometry)).field == field

    def test_lower_limit_above_upper(self, no_native: None) -> None:
        urdf = planar_urdf().replace('lower="-3.1" upper="3.1" velocity="2.0" effort="20"',
                                     'lower="1" upper="-1" velocity="2.0" effort="20"')
        assert refused(urdf).field == "urdf.joint[j1].limit"

    def test_zero_axis(self, no_native: None) -> None:
        urdf = planar_urdf().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1)
        assert refused(urdf).field == "urdf.joint[j1].axis.xyz"

    def test_nan_origin(self, no_native: None) -> None:
        urdf = planar_urdf().replace('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 nan 0"/>')
        assert refused(urdf).field == "urdf.joint[j2].origin.xyz"

    def test_mimic_joint_cannot_be_planned(self, no_native: None) -> None:
        urdf = planar_urdf().replace('<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>',
                                     '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
                                     '<mimic joint="j2"/>')
        err = refused(urdf)
        assert err.field == "planning_joints[2]" and "mimic" in err.message

    def test_floating_joint_cannot_be_planned(self, no_native: None) -> None:
        extra = ('<link name="box"/><joint name="free" type="floating"><parent link="base"/>'
                 '<child link="box"/></joint>')
        err = refused(planar_urdf(extra=extra), ee_frame="box")
        assert "floating" in err.message

    def test_zero_velocity_limit(self, no_native: None) -> None:
        urdf = planar_urdf().replace('velocity="2.0" effort="15"', 'velocity="0" effort="15"')
        assert refused(urdf).field == "urdf.joint[j2].limit"

    def test_entities_and_dtd(self, no_native: None) -> None:
        bomb = ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
                '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]><robot name="&b;"/>')
        assert "DTD" in refused(bomb).message

    def test_malformed_xml_and_wrong_root(self, no_native: None) -> None:
        assert refused("<robot><link name='a'>").field == "urdf"
        assert refused("<sdf/>").field == "urdf"
        assert refused("").field == "urdf"

    def test_srdf_that_cannot_be_meant(self, no_native: None) -> None:
        assert refused(planar_urdf(), srdf="<robot><disable_collisions").field == "srdf"
        assert refused(planar_urdf(), srdf="<sdf/>").field == "srdf"
        bad_value = ('<robot name="planar"><group_state name="home" group="arm">'
                     '<joint name="j1" value="fast"/></group_state></robot>')
        assert refused(planar_urdf(), srdf=bad_value).field == "srdf.group_state[0].joint[0].value"
        other = ('<robot name="other"><disable_collisions link1="a" link2="b" reason="x"/>'
                 '<disable_collisions link1="b" link2="c" reason="x"/></robot>')
        err = refused(planar_urdf(), srdf=other)
        assert err.field == "srdf" and "another robot" in err.message
        elsewhere = '<robot name="other"><group name="arm"><joint name="k1"/></group></robot>'
        assert "another robot" in refused(planar_urdf(), srdf=elsewhere).message

    def test_unknown_ee_frame_and_joint(self, no_native: None) -> None:
        assert refused(planar_urdf(), ee_frame="hand").field == "ee_frame"
        assert refused(planar_urdf(), planning_joints=["j1", "jx"]).field == "planning_joints[1]"

    @pytest.mark.parametrize("filename", [
        "package://pkg/../../etc/passwd.stl",
        "/etc/passwd.stl",
        "file:///etc/passwd.stl",
        "package://pkg/meshes/missing.stl",
        "meshes/link.exe",
        "..\\..\\secret.stl",
    ])
    def test_mesh_paths_are_confined(self, filename: str) -> None:
        base = f'<mesh filename="{filename}"/>'
        registry = RobotRegistry()
        spec = CustomRobotSpec(urdf=planar_urdf(base_geometry=base), ee_frame="tip",
                               meshes={"pkg/meshes/link.stl": panda_mesh_bytes()})
        with pytest.raises(InvalidRobotError) as err:
            registry.register(spec)
        # One message for every bad path (no existence oracle), no server path in it.
        assert err.value.field == "urdf.link[base].collision[0].geometry.mesh.filename"
        assert "/etc" not in err.value.message and "passwd" not in err.value.message
        assert registry._data_dir not in err.value.message

    def test_uploaded_mesh_names_are_confined(self) -> None:
        spec = CustomRobotSpec(urdf=planar_urdf(), ee_frame="tip",
                               meshes={"../outside.stl": panda_mesh_bytes()})
        with pytest.raises(InvalidRobotError) as err:
            RobotRegistry().register(spec)
        assert err.value.field.startswith("meshes[")


class TestBuilt:
    def test_planar_arm(self) -> None:
        robot = build_robot(planar_urdf(), name="planar", ee_frame="tip")
        assert robot.joint_names == ("j1", "j2", "j3")
        np.testing.assert_allclose(robot.ee_position(np.zeros(3)), [1.1, 0.0, 0.0])
        np.testing.assert_allclose(robot.ee_position(np.array([math.pi / 2, 0, 0])),
                                   [0.0, 1.1, 0.0], atol=1e-12)
        np.testing.assert_allclose(robot.velocity_limit, [2.0, 2.0, 2.0])
        np.testing.assert_allclose(robot.effort_limit, [20.0, 15.0, 10.0])

    def test_reduced_to_requested_joints(self) -> None:
        robot = build_robot(planar_urdf(), name="planar", ee_frame="tip",
                            planning_joints=["j1", "j3"], locked_joints={"j2": math.pi / 2})
        assert robot.joint_names == ("j1", "j3")
        assert dict(robot.locked_joints) == {"j2": pytest.approx(math.pi / 2)}
        # link2 (0.1 m) turned up by the locked j2, link3 straight on from it.
        np.testing.assert_allclose(robot.ee_position(np.zeros(2)), [0.5, 0.6, 0.0], atol=1e-12)

    def test_locked_value_outside_limits(self) -> None:
        err = refused(planar_urdf(), planning_joints=["j1", "j3"], locked_joints={"j2": 5.0})
        assert err.field == "locked_joints.j2"

    def test_continuous_joint_is_planned_as_an_angle(self) -> None:
        robot = build_robot(planar_urdf(joint3="continuous"), name="c", ee_frame="tip")
        assert robot.joint_kinds[2] is JointKind.CONTINUOUS
        assert robot.model.nq == 4 and robot.dof == 3
        assert math.isinf(robot.lower[2]) and math.isinf(robot.upper[2])
        x = np.array([0.3, -0.2, 2.5])
        np.testing.assert_allclose(robot.from_q(robot.to_q(x)), x)
        q = robot.to_q(x)
        assert q[2:] == pytest.approx([math.cos(2.5), math.sin(2.5)])
        assert CollisionWorld(robot).is_free(np.zeros(3))

    def test_reference_in_self_collision_is_refused(self) -> None:
        err = refused(planar_urdf(), reference=[0.0, 2.0, 2.0])
        assert err.field == "reference" and "link1" in err.message
        assert "another reference" in err.message  # other postures are free

    def test_zero_posture_in_self_collision_gets_a_free_default_reference(self) -> None:
        """Given no reference, a robot folded onto itself at zero (here clipped to [0, 2.7, 0],
        link3 back over link1) is not refused: it gets the first free SRDF group_state, else
        the free draw nearest zero, and a warning that says which; a colliding reference
        given is refused."""
        urdf = planar_urdf().replace('lower="-3.1" upper="3.1" velocity="2.0" effort="15"',
                                     'lower="2.7" upper="3.1" velocity="2.0" effort="15"')
        assert refused(urdf, reference=[0.0, 2.7, 0.0]).field == "reference"
        drawn = build_robot(urdf, name="folded", ee_frame="tip")
        assert CollisionWorld(drawn).is_free(drawn.reference)
        assert np.all(drawn.reference >= drawn.lower) and np.all(drawn.reference <= drawn.upper)
        (field, message), = drawn.warnings
        assert field == "reference" and "nearest usable posture" in message
        srdf = ('<robot name="planar"><group name="arm"><chain base_link="base" '
                'tip_link="tip"/></group><group_state name="bent" group="arm">'
                '<joint name="j1" value="0"/><joint name="j2" value="2.9"/>'
                '<joint name="j3" value="0"/></group_state>'
                '<group_state name="open" group="arm"><joint name="j1" value="0.3"/>'
                '<joint name="j2" value="2.8"/><joint name="j3" value="-1.2"/></group_state>'
                '</robot>')
        named = build_robot(urdf, name="folded", ee_frame="tip", srdf=srdf)
        assert not CollisionWorld(named).is_free(np.array([0.0, 2.9, 0.0]))  # "bent" collides
        assert named.reference.tolist() == [0.3, 2.8, -1.2]
        assert "group_state 'open'" in named.warnings[-1][1]

    def test_pairs_always_in_contact_are_not_checked_without_an_srdf(self) -> None:
        """A cover fixed to link1 around the second joint holds link2's root at every angle:
        without an SRDF the pair is taken as always in collision by design (as MoveIt's setup
        assistant counts it) and named in a warning; an SRDF decides otherwise."""
        cover = ('<link name="cover"><collision><geometry><box size="0.12 0.12 0.12"/>'
                 '</geometry></collision></link><joint name="cover_joint" type="fixed">'
                 '<parent link="link1"/><child link="cover"/><origin xyz="0.5 0 0"/></joint>')
        urdf = planar_urdf(extra=cover)
        robot = build_robot(urdf, name="covered", ee_frame="tip")
        (field, message), = robot.warnings
        assert field == "self_pairs" and "cover" in message and "link2" in message
        world = CollisionWorld(robot)
        assert world.is_free(np.zeros(3))
        # link3 still meets the cover where it folds back (the pair is kept).
        assert not world.is_free(np.array([0.0, 0.0, 2.6]))
        srdf = '<robot name="planar"></robot>'
        err = refused(urdf, srdf=srdf)
        # No posture is free while the SRDF keeps the pair: the answer says so, and what to do.
        assert err.field == "reference" and "every one of 100 sampled postures" in err.message
        assert "disable the pair" in err.message and "another reference" not in err.message

    def test_real_arm_folded_at_zero(self) -> None:
        """Unitree's Z1 (example-robot-data) folds onto itself at zero, its SRDF's "home":
        registered without a reference it starts from the SRDF's "arm_up"."""
        base = os.path.join(_share_dir(), "example-robot-data", "robots", "z1_description")
        with open(os.path.join(base, "urdf", "z1.urdf"), encoding="utf-8") as f:
            urdf = f.read()
        with open(os.path.join(base, "srdf", "z1.srdf"), encoding="utf-8") as f:
            srdf = f.read()
        robot = build_robot(urdf, name="z1", ee_frame="link06", srdf=srdf,
                            mesh_resolver=lambda n: os.path.join(_share_dir(), n))
        assert CollisionWorld(robot).is_free(robot.reference)
        assert any(f == "reference" and "'arm_up'" in m for f, m in robot.warnings)

    def test_joint_and_link_of_one_name(self) -> None:
        """SO-100 (example-robot-data) calls a joint and a link "gripper". Planned or locked
        (Pinocchio's reduction refuses the shared name, so the link's frame gives way while
        the model is reduced), the end effector named so is the link, where the full model
        puts it."""
        base = os.path.join(_share_dir(), "example-robot-data", "robots", "so_arm_description")
        with open(os.path.join(base, "urdf", "so100.urdf"), encoding="utf-8") as f:
            urdf = f.read()
        resolver = lambda n: os.path.join(_share_dir(), n)  # noqa: E731
        joints = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll",
                  "gripper"]
        robot = build_robot(urdf, name="so100", ee_frame="gripper", planning_joints=joints,
                            mesh_resolver=resolver)
        frame = robot.model.frames[robot.ee_frame_id]
        assert frame.name == "gripper" and frame.type == pin.FrameType.BODY
        locked = build_robot(urdf, name="so100", ee_frame="gripper", mesh_resolver=resolver)
        assert "gripper" not in locked.joint_names and locked.dof == 5
        frame = locked.model.frames[locked.ee_frame_id]
        assert frame.name == "gripper" and frame.type == pin.FrameType.BODY
        assert {f.name for f in locked.model.frames} >= {"gripper", "jaw"}
        assert not any("__link" in f.name for f in locked.model.frames)
        x = np.array([0.3, -0.4, 0.5, 0.2, -0.1])
        np.testing.assert_allclose(locked.ee_position(x),
                                   robot.ee_position(np.append(x, 0.0)), atol=1e-12)

    def test_srdf_entries_for_a_fuller_robot_are_skipped_with_warnings(self) -> None:
        """As MoveIt reads an SRDF: entries naming links or joints this URDF lacks are
        skipped, each with a warning that names it; the rest still apply."""
        srdf = ('<robot name="planar">'
                '<disable_collisions link1="link1" link2="nope" reason="Never"/>'
                '<disable_collisions link1="link1" link2="link3" reason="Never"/>'
                '<disable_collisions link1="link2" reason="Never"/>'
                '<group_state name="home" group="arm"><joint name="j1" value="0.3"/>'
                '<joint name="gripper" value="0.04"/></group_state></robot>')
        robot = build_robot(planar_urdf(), name="p", ee_frame="tip", srdf=srdf,
                            reference="home")
        assert robot.warnings == (
            ("srdf.disable_collisions[0]", "unknown link 'nope'; skipped"),
            ("srdf.disable_collisions[2]", "needs link1 and link2; skipped"),
            ("srdf.group_state[0].joint[1]",
             "unknown joint 'gripper' in group state 'home'; skipped"))
        links = {frozenset((robot.geometry_links[a], robot.geometry_links[b]))
                 for a, b in robot.self_pairs}
        assert frozenset(("link1", "link3")) not in links
        assert robot.reference.tolist() == [0.3, 0.0, 0.0]
        assert build_robot(planar_urdf(), name="p", ee_frame="tip").warnings == ()

    def test_srdf_groups_give_the_planning_joints_and_the_end_effector(self) -> None:
        srdf = ('<robot name="planar">'
                '<group name="first_two"><chain base_link="base" tip_link="link2"/></group>'
                '<group name="all"><group name="first_two"/><link name="link3"/></group>'
                '<group name="ghost"><joint name="nope"/><chain base_link="tip" '
                'tip_link="base"/></group>'
                '<group_state name="bent" group="all"><joint name="j1" value="0.2"/>'
                '<joint name="j2" value="0.3"/><joint name="j3" value="0.4"/></group_state>'
                '<end_effector name="hand" parent_link="tip" parent_group="all" group="x"/>'
                '</robot>')
        every = build_robot(planar_urdf(), name="p", ee_frame=None, srdf=srdf, group="all")
        assert every.joint_names == ("j1", "j2", "j3") and every.ee_frame == "tip"
        assert dict(every.groups) == {"first_two": ("j1", "j2"), "all": ("j1", "j2", "j3")}
        assert sorted(w[0] for w in every.warnings) == [
            "srdf.group[2]", "srdf.group[2].chain[1]", "srdf.group[2].joint[0]"]
        assert "holds nothing" in dict(every.warnings)["srdf.group[2]"]
        two = build_robot(planar_urdf(), name="p", ee_frame=None, srdf=srdf, group="first_two",
                          reference="bent")
        assert two.joint_names == ("j1", "j2") and two.ee_frame == "link2"  # the group's tip
        assert two.locked_joints == {"j3": 0.4} and two.reference.tolist() == [0.2, 0.3]
        assert refused(planar_urdf(), srdf=srdf, group="ghost").field == "group"
        assert refused(planar_urdf(), srdf=srdf, group="none").field == "group"

    def test_srdf_disables_a_pair(self) -> None:
        srdf = ('<robot name="planar"><disable_collisions link1="link1" link2="link3" '
                'reason="Never"/></robot>')
        robot = build_robot(planar_urdf(), name="p", ee_frame="tip", srdf=srdf)
        links = {frozenset((robot.geometry_links[a], robot.geometry_links[b]))
                 for a, b in robot.self_pairs}
        assert frozenset(("link1", "link3")) not in links
        assert CollisionWorld(robot).is_free(np.array([0.0, 2.0, 2.0]))


class TestRegistry:
    def test_uploaded_mesh_robot_is_cached_by_content(self, tmp_path) -> None:
        base = '<mesh filename="package://planar/meshes/link.stl"/>'
        spec = CustomRobotSpec(urdf=planar_urdf(base_geometry=base), ee_frame="tip",
                               meshes={"meshes/link.stl": panda_mesh_bytes()})
        registry = RobotRegistry(data_dir=str(tmp_path))
        robot_id = registry.register(spec)
        assert robot_id.startswith("sha256:") and len(robot_id) == 7 + 64
        robot = registry.get(robot_id)
        assert registry.register(spec) == robot_id and registry.get(robot_id) is robot
        # The Panda's link mesh is convex: Coal gets its hull, with the mesh's vertices.
        shape = robot.collision_model.geometryObjects[0].geometry
        assert isinstance(shape, coal.Convex) and shape.num_points == 152
        # The mesh landed in the registry's own folder, named by the id.
        mesh_path = robot.collision_model.geometryObjects[0].meshPath
        assert mesh_path.startswith(str(tmp_path)) and robot_id[7:] in mesh_path
        # Another process (a fresh registry on the same folder) gets the same id.
        assert RobotRegistry(data_dir=str(tmp_path)).register(spec) == robot_id

    def test_different_content_different_id(self) -> None:
        a = CustomRobotSpec(urdf=planar_urdf(), ee_frame="tip")
        b = CustomRobotSpec(urdf=planar_urdf(link2_length=0.12), ee_frame="tip")
        assert a.content_id() != b.content_id()
        assert a.content_id() == CustomRobotSpec(urdf=planar_urdf(), ee_frame="tip").content_id()


class TestStoredUploads:
    def test_another_registry_on_the_same_folder_finds_the_upload(self, tmp_path) -> None:
        spec = CustomRobotSpec(urdf=planar_urdf(), ee_frame="tip")
        robot_id = RobotRegistry(data_dir=str(tmp_path)).register(spec)
        other = RobotRegistry(data_dir=str(tmp_path))
        assert robot_id in other.custom_ids
        robot = other.get(robot_id)
        assert robot.name == robot_id and robot.dof == 3

    def test_a_record_that_no_longer_matches_its_id_is_ignored(self, tmp_path) -> None:
        robot_id = RobotRegistry(data_dir=str(tmp_path)).register(
            CustomRobotSpec(urdf=planar_urdf(), ee_frame="tip"))
        record = tmp_path / "robots" / (robot_id.removeprefix("sha256:") + ".json")
        record.write_text(record.read_text().replace('"tip"', '"link2"'))
        with pytest.raises(UnknownRobotError):
            RobotRegistry(data_dir=str(tmp_path)).get(robot_id)

    def test_an_id_that_is_not_hex_is_unknown(self, tmp_path) -> None:
        with pytest.raises(UnknownRobotError):
            RobotRegistry(data_dir=str(tmp_path)).get("sha256:../../etc/passwd")


def _cube(half: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """A closed cube's corners ``(8, 3)`` and its twelve outward triangles."""
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half)
                  for z in (-half, half)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    t = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    return v, t


class TestConvexMeshes:
    def test_a_cube_is_convex(self) -> None:
        assert _is_convex(*_cube())

    def test_a_dent_deeper_than_the_tolerance_is_not(self) -> None:
        v, t = _cube()
        # The +z face's centre pushed in, its two triangles split into four around it.
        centre = len(v)
        dented = np.vstack([v, [0.0, 0.0, 0.05 - 4 * CONVEX_TOLERANCE_M]])
        top = [tri for tri in t.tolist() if all(dented[i, 2] > 0 for i in tri)]
        rest = [tri for tri in t.tolist() if tri not in top]
        ring = (1, 5, 7, 3)  # the +z face's corners, counter-clockwise from outside
        fan = [(ring[k], ring[(k + 1) % 4], centre) for k in range(4)]
        assert not _is_convex(dented, np.array(rest + fan))
        # The same fan with the centre on the face is convex again.
        flat = np.vstack([v, [0.0, 0.0, 0.05]])
        assert _is_convex(flat, np.array(rest + fan))

    def test_degenerate_or_padded_meshes_stay_meshes(self) -> None:
        v, t = _cube()
        flat = v.copy()
        flat[:, 2] = 0.0
        assert not _is_convex(flat, t)  # no volume (Coal's qhull would crash on it)
        assert not _is_convex(np.vstack([v, [1.0, 0.0, 0.0]]), t)  # an unused far vertex
        assert not _is_convex(v, t[:3])
        # A plate a hundred millionth as thick as it is wide: Coal's qhull crashed the
        # process on it (a segmentation fault) when it became a convex shape.
        plate = v * np.array([3.0, 2.0, 6e-8])
        assert not _is_convex(plate, t)

    def test_builtin_meshes_become_convex_only_where_they_are(self) -> None:
        registry = RobotRegistry()
        panda = registry.get("panda")
        kinds = {type(g.geometry) for g in panda.collision_model.geometryObjects}
        assert kinds == {coal.Convex, coal.Box}  # link meshes, finger boxes
        ur5 = registry.get("ur5")  # detailed, non-convex meshes keep their triangles
        assert any(isinstance(g.geometry, coal.BVHModelBase)
                   for g in ur5.collision_model.geometryObjects)


def test_a_robot_whose_mesh_coal_cannot_hull_is_built() -> None:
    """Centauro (example-robot-data) has a collision mesh whose hull Coal refuses (a vertex
    with more than 255 neighbours): its arm is built, the mesh kept as triangles for the
    verdicts, and its distances bounded on its box's hull, so motions are still certified by
    distances (on the mesh they would fall back to margin checks, five times slower)."""
    base = os.path.join(_share_dir(), "example-robot-data", "robots", "centauro_description")
    with open(os.path.join(base, "urdf", "centauro.urdf"), encoding="utf-8") as f:
        urdf = f.read()
    robot = build_robot(urdf, name="centauro", ee_frame="ball1_tip",
                        mesh_resolver=lambda n: os.path.join(_share_dir(), n))
    assert robot.dof == 7
    world = CollisionWorld(robot)
    assert world.is_free(robot.reference)
    pelvis = next(o.geometry for o in robot.collision_model.geometryObjects
                  if o.name == "pelvis_0")
    assert isinstance(pelvis, coal.BVHModelBase)
    assert world.exact


def test_a_stale_srdf_that_names_this_robots_joints_is_read() -> None:
    """Alex's SRDF (example-robot-data) names its end effectors' links by joint names and no
    link of the URDF, but its groups name the URDF's joints: it is this robot's, read with
    warnings for what it names wrongly, not refused as another robot's."""
    stale = ('<robot name="planar"><group name="arm"><joint name="j1"/><joint name="j9"/>'
             '</group><end_effector name="hand" parent_link="palm" group="arm"/></robot>')
    robot = build_robot(planar_urdf(), name="p", ee_frame="tip", srdf=stale)
    assert any("'palm'" in m for _, m in robot.warnings)
