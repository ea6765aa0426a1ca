"""A synthetic robot of any size: the URDF of a planar chain of uniform rods (for scaling
studies, and tests that need n joints without a robot file)."""


def planar_chain(links: int, length: float = 0.3, mass: float = 1.0) -> str:
    """URDF text of ``links`` uniform rods (``length`` m, ``mass`` kg each) in a vertical plane,
    revolute about y, joints limited to +-3 rad and 5 rad/s, joint i's effort 40 x (links - i)
    N m (what the rods beyond it need with margin); the payload frame ``tip`` at the end."""
    parts = ['<robot name="chain"><link name="base"/>']
    parent = "base"
    for i in range(links):
        inertia = mass * length**2 / 12
        parts.append(f'<link name="l{i}"><inertial><origin xyz="{length / 2} 0 0"/>'
                     f'<mass value="{mass}"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="{inertia}" '
                     f'iyz="0" izz="{inertia}"/></inertial></link>')
        xyz = "0 0 0" if i == 0 else f"{length} 0 0"
        parts.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="l{i}"/><origin xyz="{xyz}"/><axis xyz="0 1 0"/>'
                     f'<limit lower="-3" upper="3" effort="{40.0 * (links - i)}" '
                     'velocity="5"/></joint>')
        parent = f"l{i}"
    parts.append(f'<link name="tip"/><joint name="tip_fixed" type="fixed"><parent link="{parent}"/>'
                 f'<child link="tip"/><origin xyz="{length} 0 0"/></joint></robot>')
    return "".join(parts)
