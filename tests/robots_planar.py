"""A hand-built planar arm whose collision answers can be worked out on paper.

Three links of 0.05 m square section lie along x when all joints are 0 and turn about z:
link1 from x = 0 to 0.5, link2 of ``link2_length``, link3 of 0.5. A small base box sits at the
origin below the arm plane. No SRDF: the self pairs are the non-adjacent ones, link1-link3 and
base-link2/link3.
"""

from __future__ import annotations

THICK = 0.05


BASE_GEOMETRY = '<box size="0.1 0.1 0.02"/>'


def link(name: str, length: float) -> str:
    """A 1 kg box link of ``length`` along x from its joint, 0.05 m square section."""
    return f"""
  <link name="{name}">
    <inertial><origin xyz="{length / 2} 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="{length / 2} 0 0"/>
      <geometry><box size="{length} {THICK} {THICK}"/></geometry></collision>
  </link>"""


def planar_urdf(*, link2_length: float = 0.1, joint3: str = "revolute", extra: str = "",
                base_geometry: str = BASE_GEOMETRY) -> str:
    """The arm's URDF; ``base_geometry`` replaces the base's shape, ``extra`` is appended."""
    limit3 = ('<limit velocity="2.0" effort="10"/>' if joint3 == "continuous"
              else '<limit lower="-3.1" upper="3.1" velocity="2.0" effort="10"/>')
    return f"""<?xml version="1.0"?>
<robot name="planar">
  <link name="base">
    <collision><origin xyz="0 0 -0.2"/><geometry>{base_geometry}</geometry></collision>
  </link>
  {link("link1", 0.5)}
  {link("link2", link2_length)}
  {link("link3", 0.5)}
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" velocity="2.0" effort="20"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" velocity="2.0" effort="15"/></joint>
  <joint name="j3" type="{joint3}"><parent link="link2"/><child link="link3"/>
    <origin xyz="{link2_length} 0 0"/><axis xyz="0 0 1"/>{limit3}</joint>
  <joint name="tip_joint" type="fixed"><parent link="link3"/><child link="tip"/>
    <origin xyz="0.5 0 0"/></joint>
  {extra}
</robot>
"""


def two_link_urdf(*, j1_limit: float = 4.0, length1: float = 0.5, length2: float = 0.5) -> str:
    """Two links turning about z (lengths ``length1``, ``length2``), tip frame at the end."""
    return f"""<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  {link("link1", length1)}
  {link("link2", length2)}
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="{-j1_limit}" upper="{j1_limit}" velocity="2.0" effort="20"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="{length1} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="2.0" effort="10"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/>
    <origin xyz="{length2} 0 0"/></joint>
</robot>
"""


def pendulum_urdf(*, mass: float = 2.0, length: float = 0.5) -> str:
    """One link turning about the base y axis, its mass at ``length`` along x (tiny inertia)."""
    return f"""<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="{length} 0 0"/><mass value="{mass}"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
    <collision><origin xyz="{length / 2} 0 0"/>
      <geometry><box size="{length} {THICK} {THICK}"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="2.0" effort="30"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="arm"/><child link="tip"/>
    <origin xyz="{length} 0 0"/></joint>
</robot>
"""


def slider_urdf() -> str:
    """A lift (a prismatic joint along z, 0 to 0.4 m, like a torso) carrying the two-link arm,
    both links turning about z with limits of +-2 rad."""
    return f"""<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <link name="carriage">
    <inertial><mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  {link("link1", 0.4)}
  {link("link2", 0.3)}
  <link name="tip"/>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="carriage"/>
    <axis xyz="0 0 1"/><limit lower="0.0" upper="0.4" velocity="0.3" effort="200"/></joint>
  <joint name="j1" type="revolute"><parent link="carriage"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="2.0" effort="20"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="2.0" effort="10"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/>
    <origin xyz="0.3 0 0"/></joint>
</robot>
"""
