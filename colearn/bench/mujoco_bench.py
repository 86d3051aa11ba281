#!/usr/bin/env python3
"""MuJoCo's side of `colearn bench sim --compare mujoco`.

Reads one JSON object on stdin:

    {"genes": [[24 floats in [0, 1]], ...], "steps": 400, "repeats": 3}

optionally with "torque_per_action" (N m per action unit; the model file's
is 250, PyBullet's; colearn's calibrated robot uses 25) and "friction" (the
floor's coefficient; default the model's, 1).

For every repeat and every gait it resets the Ant of ant.xml (beside this
script, or --model PATH) to colearn's standing pose, runs `steps` steps of
colearn's periodic controller (a port of crates/robot/src/controller.rs) through
the model's Eq. 54 position servos, and times the stepping alone
(time.perf_counter, one thread; the reset and the decoding of the genes are
outside the clock). Prints one JSON line on stdout:

    {"steps_per_second_median": ..., "repeats": [steps/s of each repeat],
     "mujoco_version": "...", "final_displacements": [[dx, dy], ...], ...}

Exit codes: 0 done; 1 bad input or model; 2 the `mujoco` package cannot be
imported (the message on stderr says how to install it). Nothing but the
result line goes to stdout.
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

# --- colearn's constants (crates/robot/src/{ant,controller,simulation}.rs) ---

#: Motors: 4 legs x (hip, knee), leg-major, as the genes are laid out.
LEGS = 4
JOINTS_PER_LEG = 2
MOTORS = LEGS * JOINTS_PER_LEG
GENES_PER_MOTOR = 3
GENE_COUNT = GENES_PER_MOTOR * MOTORS
#: Joint ranges in degrees: hip about z, knee as flexion (ant.rs).
HIP_RANGE_DEG = (-40.0, 40.0)
KNEE_RANGE_DEG = (30.0, 100.0)
#: One period is 100 steps of 0.01 s; smoothing sigma 100 ms = 10 steps.
STEPS_PER_PERIOD = 100
SMOOTHING_SIGMA_STEPS = 10.0
DT = 0.01
#: Eq. 54 gains, action units per rad and per rad/s (simulation.rs).
HIP_KP, HIP_KD = 1.43, 0.072
KNEE_KP, KNEE_KD = 1.637, 0.082
#: The model's N m per action unit (PyBullet's Ant).
MODEL_TORQUE_PER_ACTION = 250.0
#: Gap between the feet and the floor at reset (ant.rs RESET_CLEARANCE).
RESET_CLEARANCE = 0.005
#: MuJoCo's joints, in gene order; the model's actuators must be in this order.
JOINT_NAMES = ["hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3", "hip_4", "ankle_4"]
#: The shin capsules, whose length sets the reset height.
SHIN_GEOM = "left_ankle_geom"

INSTALL_HINT = "install mujoco: python3 -m venv .venv && .venv/bin/pip install mujoco"


class InputError(Exception):
    """Bad input JSON or a model that is not the Ant this script expects."""


# --- the periodic controller, ported from controller.rs ---------------------


def joint_range(joint):
    """Range (radians) of joint 0 = hip, 1 = knee flexion; as ant.rs joint_range."""
    lo, hi = HIP_RANGE_DEG if joint == 0 else KNEE_RANGE_DEG
    # Rust's f64::to_radians is x * (PI / 180): the same bits.
    return lo * (math.pi / 180.0), hi * (math.pi / 180.0)


def smoothing_kernel():
    """Normalised Gaussian truncated at 3 sigma (controller.rs smoothing_kernel)."""
    radius = math.ceil(3.0 * SMOOTHING_SIGMA_STEPS)
    kernel = [math.exp(-0.5 * (i / SMOOTHING_SIGMA_STEPS) ** 2) for i in range(-radius, radius + 1)]
    total = 0.0
    for w in kernel:
        total += w
    return [w / total for w in kernel]


def square_wave(amplitude, phase, duty):
    """+a while (k / 100 - phase) mod 1 < duty, else -a (controller.rs square_wave).

    Python's float % with a positive divisor is Rust's rem_euclid(1.0).
    """
    wave = []
    for k in range(STEPS_PER_PERIOD):
        fraction = (k / STEPS_PER_PERIOD - phase) % 1.0
        wave.append(amplitude if fraction < duty else -amplitude)
    return wave


def targets(genes):
    """angles[motor][k]: colearn's target (radians; knees as flexion) at step k
    of the period (PeriodicController::new)."""
    kernel = smoothing_kernel()
    radius = len(kernel) // 2
    angles = []
    for motor in range(MOTORS):
        i = motor * GENES_PER_MOTOR
        wave = square_wave(genes[i], genes[i + 1], genes[i + 2])
        lo, hi = joint_range(motor % JOINTS_PER_LEG)
        centre, half_width = (lo + hi) / 2.0, (hi - lo) / 2.0
        out = []
        for k in range(STEPS_PER_PERIOD):
            s = 0.0
            for j, w in enumerate(kernel):
                s += w * wave[(k + STEPS_PER_PERIOD * 2 + j - radius) % STEPS_PER_PERIOD]
            out.append(centre + half_width * s)
        angles.append(out)
    return angles


def target_rate(angles, motor, step):
    """Central difference over the circular table, rad/s (target_rate)."""
    nxt = angles[motor][(step + 1) % STEPS_PER_PERIOD]
    prev = angles[motor][(step + STEPS_PER_PERIOD - 1) % STEPS_PER_PERIOD]
    return (nxt - prev) / (2.0 * DT)


# --- the model ---------------------------------------------------------------


def load_model(mujoco, path, torque_per_action, friction):
    """Loads ant.xml, checks it is the Ant this script drives, and returns
    (model, signs, ratios): MuJoCo angle = sign x colearn angle per motor, and
    kv / kp of every servo (= Kd / Kp)."""
    try:
        model = mujoco.MjModel.from_xml_path(path)
    except Exception as e:  # mujoco raises ValueError with the parser's message
        raise InputError(f"cannot load the model {path}: {e}") from e
    if model.nu != MOTORS:
        raise InputError(f"{path}: expected {MOTORS} actuators, found {model.nu}")
    if abs(model.opt.timestep - DT) > 1e-12:
        raise InputError(f"{path}: timestep {model.opt.timestep}, expected {DT}")
    signs, ratios = [], []
    for motor, name in enumerate(JOINT_NAMES):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise InputError(f"{path}: no joint named {name}")
        if model.actuator_trnid[motor, 0] != jid:
            raise InputError(f"{path}: actuator {motor} must drive {name} (gene order)")
        lo, hi = model.jnt_range[jid]
        sign = -1.0 if hi <= 0.0 else 1.0
        want = joint_range(motor % JOINTS_PER_LEG)
        got = sorted((sign * lo, sign * hi))
        if max(abs(got[0] - want[0]), abs(got[1] - want[1])) > 1e-9:
            raise InputError(f"{path}: joint {name} range {model.jnt_range[jid]} is not colearn's")
        kp = model.actuator_gainprm[motor, 0]
        kv = -model.actuator_biasprm[motor, 2]
        if not (kp > 0.0 and model.actuator_biasprm[motor, 1] == -kp):
            raise InputError(f"{path}: actuator {motor} is not a position servo")
        Kp, Kd = (HIP_KP, HIP_KD) if motor % JOINTS_PER_LEG == 0 else (KNEE_KP, KNEE_KD)
        for got_gain, gain in ((kp, Kp), (kv, Kd)):
            if abs(got_gain - gain * MODEL_TORQUE_PER_ACTION) > 1e-9:
                raise InputError(f"{path}: actuator {motor} gains kp {kp} kv {kv} are not Eq. 54 x 250")
        signs.append(sign)
        ratios.append(kv / kp)
    if torque_per_action is not None:
        scale = torque_per_action / MODEL_TORQUE_PER_ACTION
        model.actuator_gainprm[:, 0] *= scale
        model.actuator_biasprm[:, 1:3] *= scale
        model.actuator_forcerange[:] *= scale
    if friction is not None:
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        if floor < 0:
            raise InputError(f"{path}: no geom named floor")
        model.geom_friction[floor, 0] = friction
    return model, signs, ratios


def standing_pose(mujoco, model, signs):
    """colearn's reset pose (ant.rs reset_height): hips 0, knees at mid-range
    flexion, torso centre at shin length x sin(flexion) + radius + 5 mm."""
    shin = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, SHIN_GEOM)
    radius, half_length = model.geom_size[shin, 0], model.geom_size[shin, 1]
    knee = sum(joint_range(1)) / 2.0
    qpos = list(model.qpos0)
    qpos[0:7] = [0.0, 0.0, 2.0 * half_length * math.sin(knee) + radius + RESET_CLEARANCE, 1.0, 0.0, 0.0, 0.0]
    for motor, name in enumerate(JOINT_NAMES):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        qpos[model.jnt_qposadr[jid]] = signs[motor] * sum(joint_range(motor % JOINTS_PER_LEG)) / 2.0
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "stand")
    if key >= 0:
        drift = max(abs(a - b) for a, b in zip(qpos, model.key_qpos[key]))
        if drift > 1e-9:
            raise InputError(f"the model's keyframe 'stand' differs from colearn's reset pose by {drift}")
    return qpos


def ctrl_table(genes, signs, ratios):
    """ctrl[k][m] over one period: sign x (target + Kd / Kp x target rate), so
    the servo's kp (ctrl - q) - kv qdot is Eq. 54's Kp (target - q) +
    Kd (rate - qdot), x torque per action, in MuJoCo's joint sign."""
    angles = targets(genes)
    return [
        [signs[m] * (angles[m][k] + ratios[m] * target_rate(angles, m, k)) for m in range(MOTORS)]
        for k in range(STEPS_PER_PERIOD)
    ]


# --- the run -------------------------------------------------------------------


def parse_request(text):
    try:
        request = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"stdin is not JSON: {e}") from e
    if not isinstance(request, dict):
        raise InputError("stdin must hold one JSON object")
    genes = request.get("genes")
    if not isinstance(genes, list) or not genes:
        raise InputError('"genes" must be a non-empty list of 24-number lists')
    for g, vector in enumerate(genes):
        if not isinstance(vector, list) or len(vector) != GENE_COUNT:
            raise InputError(f"genes[{g}] must be a list of {GENE_COUNT} numbers")
        for i, x in enumerate(vector):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not (0.0 <= x <= 1.0):
                raise InputError(f"genes[{g}][{i}] must be a number in [0, 1], got {x!r}")
    steps = request.get("steps", 400)
    repeats = request.get("repeats", 1)
    for name, value in (("steps", steps), ("repeats", repeats)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f'"{name}" must be a positive integer, got {value!r}')
    torque = request.get("torque_per_action")
    friction = request.get("friction")
    for name, value in (("torque_per_action", torque), ("friction", friction)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0):
            raise InputError(f'"{name}" must be a positive number, got {value!r}')
    return [[float(x) for x in v] for v in genes], steps, repeats, torque, friction


def run(mujoco, np, request_text, model_path):
    genes, steps, repeats, torque, friction = parse_request(request_text)
    model, signs, ratios = load_model(mujoco, model_path, torque, friction)
    pose = np.array(standing_pose(mujoco, model, signs))
    tables = [np.array(ctrl_table(g, signs, ratios)) for g in genes]
    data = mujoco.MjData(model)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)

    per_repeat = []
    displacements, heights, instabilities = None, None, None
    for _ in range(repeats):
        elapsed = 0.0
        ends, tops, unstable = [], [], []
        for table in tables:
            mujoco.mj_resetData(model, data)
            data.qpos[:] = pose
            mujoco.mj_forward(model, data)
            x0, y0 = data.qpos[0], data.qpos[1]
            w, z = data.qpos[3], data.qpos[6]
            yaw0 = math.atan2(2.0 * w * z, 1.0 - 2.0 * z * z)  # upright at reset
            rows = [table[k % STEPS_PER_PERIOD] for k in range(steps)]
            ctrl, step, model_, data_ = data.ctrl, mujoco.mj_step, model, data
            start = time.perf_counter()
            for row in rows:
                ctrl[:] = row
                step(model_, data_)
            elapsed += time.perf_counter() - start
            dx, dy = data.qpos[0] - x0, data.qpos[1] - y0
            c, s = math.cos(yaw0), math.sin(yaw0)
            ends.append([c * dx + s * dy, -s * dx + c * dy])  # start frame, as execute.rs
            tops.append(float(data.xpos[torso, 2]))
            unstable.append(int(data.warning[bad_qacc].number))
        per_repeat.append(len(tables) * steps / elapsed)
        if displacements is None:
            displacements, heights, instabilities = ends, tops, unstable
    if any(instabilities):
        print(
            f"mujoco_bench: MuJoCo reported unstable accelerations (and reset the state) "
            f"in gaits {[i for i, n in enumerate(instabilities) if n]}",
            file=sys.stderr,
        )
    return {
        "steps_per_second_median": statistics.median(per_repeat),
        "repeats": per_repeat,
        "mujoco_version": mujoco.__version__,
        "final_displacements": [[float(dx), float(dy)] for dx, dy in displacements],
        "final_heights": heights,
        "instabilities": instabilities,
        "gaits": len(tables),
        "steps": steps,
        "torque_per_action": MODEL_TORQUE_PER_ACTION if torque is None else float(torque),
        "friction": float(model.geom_friction[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"), 0]),
        "model": os.path.abspath(model_path),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--model",
        default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "ant.xml"),
        help="the MJCF model (default: ant.xml beside this script)",
    )
    args = parser.parse_args()
    try:
        import mujoco
        import numpy as np
    except ImportError as e:
        print(f"mujoco_bench: cannot import the mujoco package ({e}) with {sys.executable}; {INSTALL_HINT}",
              file=sys.stderr)
        return 2
    try:
        result = run(mujoco, np, sys.stdin.read(), args.model)
    except InputError as e:
        print(f"mujoco_bench: {e}", file=sys.stderr)
        return 1
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
