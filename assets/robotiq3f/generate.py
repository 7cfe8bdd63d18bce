# Generates robotiq3f.urdf (run from this folder): box inertias and shapes from SPEC section 3.
import math
def box_inertia(m, sx, sy, sz):
    return (m*(sy*sy+sz*sz)/12, m*(sx*sx+sz*sz)/12, m*(sx*sx+sy*sy)/12)
T, W = 0.018, 0.022  # phalanx thickness (closing direction), width (along the joint axis)
SPLAY = 18.0
out = []
o = out.append
o('<?xml version="1.0"?>')
o('''<!--
  Robotiq 3-Finger Adaptive Gripper for TriGrasp: simple box collision shapes, masses, ranges
  and finger bases from SPEC section 3 (public URDF layout, thesis eqs. 4.4.1-4.4.3).

  Palm frame (link "palm"), the public URDF convention:
    +y  approach direction (palm normal, from the palm towards the object)
    +x  towards finger A (the thumb); fingers B and C sit at -x
    +z  towards finger B (C is on the -z side)
  Finger bases on the palm face y = 21.4 mm: A (+45.5, 21.4, 0) mm, B (-45.5, 21.4, +36) mm,
  C (-45.5, 21.4, -36) mm. Joint 1 lies 20 mm above the base along +y.

  Mounting: the coupling face is the palm's back face y = -55 mm ("tool0" mount point, link
  "palm_mount"); the flange z axis is the palm +y axis. The tool point ("tcp") is 150 mm from
  the mount along +y, at palm (0, 95, 0) mm, between the middle phalanges of the open hand:
  the arm module's default tool transform (0.276 m past the wrist centre = 0.150 m past the
  flange) lands on it.

  Joint angles are the thesis's theta1..3 (zero open/straight, positive closing). At theta = 0
  each finger is splayed 18 deg outwards (the fixed rotation in joint 1's origin), which opens
  the fingertips to about 158 mm between their inner faces (Robotiq: 155 mm aperture).
  Scissor joints turn B by +angle about +y and C by +angle about -y: positive turns them
  towards each other (pinch, +11 deg), negative spreads them (wide, -16.5 deg).
-->''')
o('<robot name="robotiq3f">')
def link(name, mass=None, size=None, at=None):
    o(f'  <link name="{name}">')
    if mass is not None:
        ixx, iyy, izz = box_inertia(mass, *size)
        o(f'    <inertial><origin xyz="{at[0]:.5f} {at[1]:.5f} {at[2]:.5f}"/><mass value="{mass}"/>'
          f'<inertia ixx="{ixx:.4e}" ixy="0" ixz="0" iyy="{iyy:.4e}" iyz="0" izz="{izz:.4e}"/></inertial>')
    if size is not None:
        o(f'    <collision><origin xyz="{at[0]:.5f} {at[1]:.5f} {at[2]:.5f}"/>'
          f'<geometry><box size="{size[0]:.4f} {size[1]:.4f} {size[2]:.4f}"/></geometry></collision>')
    o('  </link>')
def joint(name, typ, parent, child, xyz, rpy=(0,0,0), axis=None, lim=None):
    o(f'  <joint name="{name}" type="{typ}">')
    o(f'    <parent link="{parent}"/><child link="{child}"/>')
    o(f'    <origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" rpy="{rpy[0]:.10f} {rpy[1]:.10f} {rpy[2]:.10f}"/>')
    if axis: o(f'    <axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>')
    if lim: o(f'    <limit lower="{math.radians(lim[0]):.10f}" upper="{math.radians(lim[1]):.10f}" effort="{lim[2]}" velocity="{lim[3]}"/>')
    o('  </joint>')
# palm: x 140 mm, y from -55 to +21.4 mm, z 120 mm
py0, py1 = -0.055, 0.0214
link("palm", 1.726, (0.140, py1-py0, 0.120), (0, (py0+py1)/2, 0))
link("palm_mount"); link("tcp")
joint("palm_mount_joint", "fixed", "palm", "palm_mount", (0, py0, 0), (-math.pi/2, 0, 0))
joint("tcp_joint", "fixed", "palm", "tcp", (0, 0.095, 0), (-math.pi/2, 0, 0))
bases = {"a": (0.0455, 0.0214, 0.0), "b": (-0.0455, 0.0214, 0.036), "c": (-0.0455, 0.0214, -0.036)}
for f, b in bases.items():
    base = f"finger_{f}_base"
    # knuckle from the palm face to joint 1 (20 mm), massless (its mass is the palm's)
    o(f'  <link name="{base}"><collision><origin xyz="0 0.0100 0"/><geometry><box size="{T} 0.0200 {W}"/></geometry></collision></link>')
    if f == "a":
        joint(f"palm_finger_{f}_joint", "fixed", "palm", base, b)
    else:
        ax = (0, 1, 0) if f == "b" else (0, -1, 0)
        joint(f"palm_finger_{f}_joint", "revolute", "palm", base, b, (0, math.pi, 0), ax, (-16.5, 11.0, 2.0, 1.0))
    lens = (0.057, 0.039, 0.040); masses = (0.126, 0.060, 0.024)
    ranges = ((0, 67), (0, 90), (-55, 43))
    prev = base; origin = (0, 0.020, 0); rpy = (0, 0, -math.radians(SPLAY))
    for k in range(3):
        child = f"finger_{f}_link_{k+1}"
        L = lens[k]
        link(child, masses[k], (T, L, W), (0, L/2, 0))
        joint(f"finger_{f}_joint_{k+1}", "revolute", prev, child, origin, rpy, (0, 0, 1), (ranges[k][0], ranges[k][1], 10.0, 3.0))
        prev = child; origin = (0, L, 0); rpy = (0, 0, 0)
o('</robot>')
open("robotiq3f.urdf", "w").write("\n".join(out) + "\n")
