"""Writes the test objects in this directory (run from the repository root:
``python tests/data/objects/make.py``); the files are committed, this says how they came.

juice_box/: a textured OBJ box in millimetres (as CAD exports are), with its MTL and a
printed-label texture; spray_can/: a one-link URDF around an STL cylinder; blob/: a
nameless lumpy shape (clutter nobody asks for).
"""

from pathlib import Path

import cv2
import numpy as np
import trimesh

HERE = Path(__file__).parent


def juice_box() -> None:
    d = HERE / "juice_box"
    d.mkdir(exist_ok=True)
    hx, hy, hz = 22.0, 14.0, 45.0  # half extents [mm]: 44 x 28 x 90 mm
    tex = np.full((64, 64, 3), (40, 160, 230), np.uint8)  # orange-ish label (BGR)
    cv2.putText(tex, "JUICE", (2, 38), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
    cv2.rectangle(tex, (0, 50), (63, 63), (30, 120, 30), -1)
    cv2.imwrite(str(d / "texture.png"), tex)
    corners = [(sx * hx, sy * hy, sz * hz) for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    lines = ["mtllib textured.mtl", "o juice_box", "usemtl label"]
    lines += [f"v {x:.1f} {y:.1f} {z + hz:.1f}" for x, y, z in corners]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    for f in faces:
        a, b, c, e = (i + 1 for i in f)
        lines += [f"f {a}/1 {b}/2 {c}/3", f"f {a}/1 {c}/3 {e}/4"]
    (d / "textured.obj").write_text("\n".join(lines) + "\n")
    (d / "textured.mtl").write_text("newmtl label\nKd 1 1 1\nmap_Kd texture.png\n")


def spray_can() -> None:
    d = HERE / "spray_can"
    d.mkdir(exist_ok=True)
    trimesh.creation.cylinder(radius=0.026, height=0.12, sections=24).export(d / "can.stl")
    (d / "can.urdf").write_text("""<?xml version="1.0"?>
<robot name="spray_can">
  <link name="body">
    <inertial><mass value="0.2"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="can.stl" scale="1 1 1"/></geometry>
      <material name="blue"><color rgba="0.1 0.3 0.8 1"/></material></visual>
    <collision><geometry><mesh filename="can.stl" scale="1 1 1"/></geometry></collision>
  </link>
</robot>
""")


def blob() -> None:
    d = HERE / "blob"
    d.mkdir(exist_ok=True)
    m = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    rng = np.random.default_rng(0)
    m.vertices *= rng.uniform(0.8, 1.2, size=(len(m.vertices), 1)) * [1.4, 1.0, 0.7]
    m.export(d / "blob.obj")


if __name__ == "__main__":
    juice_box()
    spray_can()
    blob()
