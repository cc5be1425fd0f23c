"""MJCF of the Avoiding scene: a rod on two slide joints tracking a desired xy."""
import mujoco

from corde_envs.avoiding.geometry import OBSTACLES, PHYSICS_DT, ROD_RADIUS

# Position servo per axis: kp / kv critically damped for the rod's mass.
ROD_MASS = 1.0
SERVO_KP = 10000.0
SERVO_KV = 2.0 * (SERVO_KP * ROD_MASS) ** 0.5


def avoiding_xml() -> str:
    obstacles = "\n".join(
        f'    <geom name="obstacle{i}" type="cylinder" pos="{x} {y} 0.05" size="{r} 0.05" '
        f'contype="1" conaffinity="0" rgba="0.8 0.2 0.2 1"/>'
        for i, (x, y, r) in enumerate(OBSTACLES)
    )
    return f"""
<mujoco model="avoiding">
  <option timestep="{PHYSICS_DT}" gravity="0 0 0" integrator="implicitfast"/>
  <worldbody>
{obstacles}
    <body name="rod" pos="0 0 0.05">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="rod" type="cylinder" size="{ROD_RADIUS} 0.06" mass="{ROD_MASS}"
            contype="0" conaffinity="1" rgba="0.2 0.4 0.9 1"/>
    </body>
  </worldbody>
  <actuator>
    <position name="x" joint="x" kp="{SERVO_KP}" kv="{SERVO_KV}" ctrllimited="false"/>
    <position name="y" joint="y" kp="{SERVO_KP}" kv="{SERVO_KV}" ctrllimited="false"/>
  </actuator>
</mujoco>
"""


def load_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(avoiding_xml())
