#!/usr/bin/env python3
"""Stable-Baselines3 reference for `curriculum bench e2e` (optional; see bench/README.md).

`curriculum bench e2e` (src/bench.rs `bench_e2e`) trains on the E8 task for a fixed time
and reports agent steps/s (env steps summed over the envs). This script does the same
with the Python stack a user would reach for: the same MuJoCo model and env, written as a
gymnasium.Env, driven by stock stable-baselines3 DQN on PyTorch.

The env is a line-by-line copy of src/env/grasp.rs `GraspEnv` with `Task::default()`,
hand `mpl` (models/mpl.hand.yaml), fingers thumb + index:
  model      models/mpl_hand.xml as it is (the file our code loads; nothing generated);
             Euler, 2 ms step; 10 physics steps per agent step (task.substeps)
  obs (15)   qpos of thumb_ABD, thumb_MCP, thumb_PIP, thumb_DIP, index_ABD, index_MCP,
             index_PIP, index_DIP; qpos of arm_z; touch S_thumb_proximal, S_thumb_medial,
             S_thumb_distal, S_index_proximal, S_index_medial, S_index_distal clipped to
             [0, 20]; raw values (task.scale_inputs is off), float32
  actions    Discrete(21) = 7 actuators x ops (-, 0, +), in Layout order A_thumb_ABD,
             A_thumb_MCP, A_thumb_PIP, A_thumb_DIP, A_index_ABD, A_index_MCP, A_arm_z;
             action a moves actuator a // 3's target by (a % 3 - 1) steps (0.05 rad for
             a joint, 0.01 m for the arm), clamped to its ctrlrange
  reset      mj_resetData; cube 0.025 m half-size, density 300, at (0, 0) resting 0.5 mm
             above the table; arm_z qpos and target 0.17; the hand's preshape as qpos and
             targets (other targets = their joint's qpos0, clamped to ctrlrange); forward;
             50 physics steps to settle; first observation
  reward     object centre above 0.25 m: +10, terminated (success); else +0.1 if it rose
             more than 1e-4 m this step, else -0.11 (lift_delta)
  end        terminated at the goal; truncated after 500 agent steps, or at once when
             MuJoCo warns during the step (unstable: reward 0)

The learner is stock SB3 DQN with our AgentConfig values where SB3 has the knob:
net [hidden] ReLU, Adam lr 1e-4 eps 1e-7, gamma 0.99, batch 64, 300,000-slot replay,
learning from step 64, one update per 4 agent steps (train_freq counts VecEnv steps,
so with k envs train_freq = 4 / k), hard target copy every 1000 updates (4000 agent
steps), epsilon 1.0 -> 0.01 linearly over 1.5M steps (our 3000 episodes x 500 steps; in
a 20 s run it stays ~1). Where stock SB3 differs from ours (uniform replay instead of
prioritised, max instead of Double-DQN targets unless --ddqn, Huber instead of MSE
unless --ddqn, gradient-norm clipping always computed, no Q forward on exploring steps
unless --act-forward) bench/README.md lists it.

Usage:
  python bench/sb3_reference.py --hidden 1024,1024 --seconds 20 --envs 2
  python bench/sb3_reference.py --hidden 256,256 --vec both
  python bench/sb3_reference.py --check
"""
import argparse
import os
import sys
import time
from pathlib import Path

# As in torch_reference.py: OpenMP threads that spin while they wait collapse on a shared,
# oversubscribed 2-core machine. Set OMP_WAIT_POLICY=ACTIVE to override.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MODEL_XML = ROOT / "models" / "mpl_hand.xml"

# --- models/mpl.hand.yaml, fingers [thumb, index] (hand order), and Task::default() ---
OBS_JOINTS = [
    "thumb_ABD", "thumb_MCP", "thumb_PIP", "thumb_DIP",
    "index_ABD", "index_MCP", "index_PIP", "index_DIP",
]
ARM_Z_JOINT, ARM_Z_ACT = "arm_z", "A_arm_z"
OBS_TOUCH = [
    "S_thumb_proximal", "S_thumb_medial", "S_thumb_distal",
    "S_index_proximal", "S_index_medial", "S_index_distal",
]
ACTUATORS = [
    "A_thumb_ABD", "A_thumb_MCP", "A_thumb_PIP", "A_thumb_DIP",
    "A_index_ABD", "A_index_MCP", ARM_Z_ACT,
]
OPS = ("-", "0", "+")
OP_SIGN = (-1.0, 0.0, 1.0)
PRESHAPE = {
    "wrist_FLEX": -0.8, "thumb_ABD": 1.57, "thumb_MCP": 0.0, "thumb_PIP": 0.0,
    "thumb_DIP": 0.0, "index_MCP": 0.25, "middle_MCP": 0.3, "ring_MCP": 0.9,
    "pinky_MCP": 0.9,
}
JOINT_STEP, ARM_STEP = 0.05, 0.01
OBJECT_BODY = OBJECT_GEOM = OBJECT_JOINT = "object"
CUBE_HALF, OBJECT_DENSITY = 0.025, 300.0
START_HEIGHT, GOAL_HEIGHT = 0.17, 0.25
EPISODE_STEPS, SUBSTEPS, SETTLE_STEPS = 500, 10, 50
TOUCH_CLIP = 20.0
RISE_EPS = 1e-4  # src/env/grasp.rs RISE_EPS


def _quiet_warnings():
    # Our shim counts MuJoCo warnings instead of printing them (and writing
    # MUJOCO_LOG.TXT); the env reads d.warning[].number either way.
    if hasattr(mujoco, "set_mju_user_warning"):
        mujoco.set_mju_user_warning(lambda msg: None)


class E8GraspEnv(gym.Env):
    """src/env/grasp.rs GraspEnv on the MPL hand, thumb + index, Task::default()."""

    metadata = {"render_modes": []}

    def __init__(self):
        super().__init__()
        _quiet_warnings()
        m = mujoco.MjModel.from_xml_path(str(MODEL_XML))
        self.m, self.d = m, mujoco.MjData(m)

        def jid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)

        def aid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

        def sid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)

        for kind, names, f in [
            ("joint", OBS_JOINTS + [ARM_Z_JOINT, OBJECT_JOINT] + list(PRESHAPE), jid),
            ("actuator", ACTUATORS, aid),
            ("sensor", OBS_TOUCH, sid),
        ]:
            missing = [n for n in names if f(n) < 0]
            if missing:
                raise ValueError(f"{MODEL_XML}: no {kind} {missing}")

        self.obs_qpos = np.array(
            [m.jnt_qposadr[jid(j)] for j in OBS_JOINTS + [ARM_Z_JOINT]], dtype=np.int64
        )
        self.obs_touch = np.array([m.sensor_adr[sid(s)] for s in OBS_TOUCH], dtype=np.int64)
        # (actuator id, step, lo, hi) per actuator group, in Layout order.
        self.controlled = [
            (
                aid(a),
                ARM_STEP if a == ARM_Z_ACT else JOINT_STEP,
                float(m.actuator_ctrlrange[aid(a)][0]),
                float(m.actuator_ctrlrange[aid(a)][1]),
            )
            for a in ACTUATORS
        ]
        # Start targets for ALL actuators: `A_<joint>` -> preshape angle, else the joint's
        # qpos0, else 0; clamped into the actuator's ctrlrange.
        self.start_targets = np.zeros(m.nu)
        for a in range(m.nu):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or ""
            joint = name[2:] if name.startswith("A_") else name
            if joint in PRESHAPE:
                v = PRESHAPE[joint]
            elif jid(joint) >= 0:
                v = float(m.qpos0[m.jnt_qposadr[jid(joint)]])
            else:
                v = 0.0
            lo, hi = m.actuator_ctrlrange[a]
            self.start_targets[a] = min(max(v, lo), hi)
        self.preshape_qpos = [(int(m.jnt_qposadr[jid(j)]), v) for j, v in PRESHAPE.items()]
        self.arm_z_qpos = int(m.jnt_qposadr[jid(ARM_Z_JOINT)])
        self.arm_z_act = aid(ARM_Z_ACT)
        self.object_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        self.object_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, OBJECT_GEOM)
        self.object_qpos = int(m.jnt_qposadr[jid(OBJECT_JOINT)])
        self.object_home = (float(m.body_pos[self.object_body][0]),
                            float(m.body_pos[self.object_body][1]))
        self.shape_set = False
        self.t = 0
        self.prev_obj_z = 0.0
        self.warn_seen = 0
        mujoco.mj_forward(m, self.d)

        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(len(OBS_JOINTS) + 1 + len(OBS_TOUCH),), dtype=np.float32
        )
        self.action_space = gym.spaces.Discrete(len(ACTUATORS) * len(OPS))

    # Names in Layout order, for --check.
    @staticmethod
    def input_names():
        return ([f"joint:{j}" for j in OBS_JOINTS] + ["arm:z"]
                + [f"touch:{s}" for s in OBS_TOUCH])

    @staticmethod
    def output_names():
        return [f"{a}:{o}" for a in ACTUATORS for o in OPS]

    def _warnings(self):
        return int(self.d.warning.number.sum())

    def _set_cube(self):
        # Model::set_geom_shape(object, Box{half 0.025}, density 300) + mj_setConst, as on
        # the first reset of every GraspEnv (the XML already holds this cube, so it only
        # rewrites the same values).
        m, g, h = self.m, self.object_geom, CUBE_HALF
        m.geom_type[g] = mujoco.mjtGeom.mjGEOM_BOX
        m.geom_size[g] = [h, h, h]
        m.geom_rbound[g] = np.sqrt(3 * h * h)
        b = m.geom_bodyid[g]
        mass = OBJECT_DENSITY * 8 * h * h * h
        side = 2 * h
        m.body_mass[b] = mass
        m.body_inertia[b] = [mass * (side * side + side * side) / 12.0] * 3
        mujoco.mj_setConst(m, self.d)

    def _obs(self):
        d = self.d
        o = np.empty(self.observation_space.shape, dtype=np.float32)
        n = len(self.obs_qpos)
        o[:n] = d.qpos[self.obs_qpos]
        o[n:] = np.minimum(np.maximum(d.sensordata[self.obs_touch], 0.0), TOUCH_CLIP)
        return o

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        m, d = self.m, self.d
        mujoco.mj_resetData(m, d)
        if not self.shape_set:
            self._set_cube()
            self.shape_set = True
        oq = self.object_qpos
        hx, hy = self.object_home
        # placement_radius 0: no offset. One object: the draw picks it every time.
        d.qpos[oq:oq + 7] = [hx, hy, CUBE_HALF + 0.0005, 1.0, 0.0, 0.0, 0.0]
        d.qpos[self.arm_z_qpos] = START_HEIGHT
        for adr, v in self.preshape_qpos:
            d.qpos[adr] = v
        d.ctrl[:] = self.start_targets
        lo, hi = m.actuator_ctrlrange[self.arm_z_act]
        d.ctrl[self.arm_z_act] = min(max(START_HEIGHT, lo), hi)
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=SETTLE_STEPS)  # let the coupled joints and object settle
        self.warn_seen = self._warnings()  # warnings while settling are not counted
        self.t = 0
        self.prev_obj_z = float(d.xpos[self.object_body][2])
        return self._obs(), {}

    def step(self, action):
        m, d = self.m, self.d
        g, op = divmod(int(action), len(OPS))
        act, step, lo, hi = self.controlled[g]
        d.ctrl[act] = min(max(d.ctrl[act] + OP_SIGN[op] * step, lo), hi)
        mujoco.mj_step(m, d, nstep=SUBSTEPS)
        self.t += 1
        z = float(d.xpos[self.object_body][2])
        w = self._warnings()
        unstable = w > self.warn_seen or not np.isfinite(z) or not np.isfinite(d.qpos).all()
        self.warn_seen = w
        terminated = success = False
        if unstable:
            reward = 0.0
        elif z > GOAL_HEIGHT:
            reward, terminated, success = 10.0, True, True
        elif z > self.prev_obj_z + RISE_EPS:
            reward = 0.1
        else:
            reward = -0.11
        self.prev_obj_z = z
        truncated = not terminated and (unstable or self.t >= EPISODE_STEPS)
        info = {"is_success": success, "unstable": unstable}
        # Rewards are f32 on our side.
        return self._obs(), float(np.float32(reward)), terminated, truncated, info


# ------------------------------------------------------------------------------ --check


def scripted_lift(env):
    """src/env/scripted.rs close_then_lift with the hand's check: (descend 7, close
    A_index_MCP, A_thumb_MCP, A_thumb_PIP in turn for 30 steps, then raise the arm).
    `curriculum env check mpl` prints its result on our side."""
    out = env.output_names()
    down, up = out.index(f"{ARM_Z_ACT}:-"), out.index(f"{ARM_Z_ACT}:+")
    close = [out.index(f"{a}:+") for a in ["A_index_MCP", "A_thumb_MCP", "A_thumb_PIP"]]
    env.reset()
    t = 0
    while True:
        if t < 7:
            a = down
        elif t < 7 + 30:
            a = close[(t - 7) % len(close)]
        else:
            a = up
        _, r, term, trunc, info = env.step(a)
        t += 1
        if term or trunc:
            return t, info["is_success"], float(env.d.xpos[env.object_body][2])


def check(episodes, seed):
    env = E8GraspEnv()
    obs, _ = env.reset()
    print(f"model {MODEL_XML} (mujoco {mujoco.__version__}): nq {env.m.nq}, nu {env.m.nu}, "
          f"nsensor {env.m.nsensor}, timestep {env.m.opt.timestep} s, "
          f"{SUBSTEPS} substeps per agent step")
    print(f"obs size {env.observation_space.shape[0]}, actions {env.action_space.n}")
    print("first observation:")
    for n, v in zip(env.input_names(), obs):
        print(f"  {n:<24} {v: .6f}")
    print("outputs: " + " ".join(env.output_names()))
    t, ok, z = scripted_lift(env)
    print(f"scripted lift (as `curriculum env check mpl`): "
          f"{'LIFTED' if ok else 'FAILED'} after {t} steps: object at z = {z:.3f} m "
          f"(goal {GOAL_HEIGHT:.3f})")
    rng = np.random.default_rng(seed)
    lengths, returns, steps, t0 = [], [], 0, time.perf_counter()
    for ep in range(episodes):
        env.reset()
        ret, n = 0.0, 0
        while True:
            _, r, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
            ret += r
            n += 1
            if term or trunc:
                break
        steps += n
        lengths.append(n)
        returns.append(ret)
        print(f"random episode {ep}: length {n}, return {ret:.2f}, "
              f"{'success' if info['is_success'] else 'no success'}"
              f"{', unstable' if info['unstable'] else ''}")
    secs = time.perf_counter() - t0
    print(f"random episodes: mean length {np.mean(lengths):.1f}, mean return "
          f"{np.mean(returns):.2f}; {steps / secs:.0f} env steps/s (1 env, resets included; "
          f"cf. `curriculum bench env` \"mpl: env steps (10 substeps), 1 env(s)\")")
    # src/bench.rs bench_env's raw mj_step figure: a fresh MjData (ctrl 0) from the start
    # pose, stepped 100 at a time, put back to the start pose every 5 s of sim time.
    env.reset()
    d = mujoco.MjData(env.m)
    d.qpos[:] = env.d.qpos
    mujoco.mj_forward(env.m, d)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < 2.0:
        mujoco.mj_step(env.m, d, nstep=100)
        n += 100
        if d.time > 5.0:
            d.qpos[:] = env.d.qpos
            d.qvel[:] = 0.0
    print(f"mj_step, 1 thread: {n / (time.perf_counter() - t0):.0f} steps/s "
          f"(cf. `curriculum bench env` \"mpl: mj_step, 1 thread\")")


# ---------------------------------------------------------------------------- benchmark


def make_dqn_classes():
    import torch as th
    import torch.nn.functional as F
    from stable_baselines3 import DQN

    class DoubleDQN(DQN):
        """DQN.train with Double-DQN targets (online net picks a*, target net evaluates
        it) and MSE loss, as src/agent/mod.rs `Agent::learn` (without PER)."""

        def train(self, gradient_steps, batch_size=100):
            self.policy.set_training_mode(True)
            self._update_learning_rate(self.policy.optimizer)
            losses = []
            for _ in range(gradient_steps):
                data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
                discounts = getattr(data, "discounts", None)
                if discounts is None:
                    discounts = self.gamma
                with th.no_grad():
                    a_star = self.q_net(data.next_observations).argmax(dim=1, keepdim=True)
                    next_q = th.gather(self.q_net_target(data.next_observations), 1, a_star)
                    target = data.rewards + (1 - data.dones) * discounts * next_q
                q = th.gather(self.q_net(data.observations), 1, data.actions.long())
                loss = F.mse_loss(q, target)
                losses.append(loss.item())
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += gradient_steps
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            self.logger.record("train/loss", np.mean(losses))

    def with_act_forward(cls):
        class ActForward(cls):
            """Run the Q forward on every acting step, exploring or not, as ours does
            (Agent::act computes Q for the batch, then maybe replaces the argmax)."""

            def predict(self, observation, state=None, episode_start=None,
                        deterministic=False):
                action, state = self.policy.predict(observation, state, episode_start,
                                                    deterministic)
                if not deterministic and np.random.rand() < self.exploration_rate:
                    action = np.array([self.action_space.sample()
                                       for _ in range(observation.shape[0])])
                return action, state

        ActForward.__name__ = cls.__name__ + "ActForward"
        return ActForward

    return DQN, DoubleDQN, with_act_forward


def bench(hidden, seconds, n_envs, vec, ddqn, act_forward, seed):
    import torch as th
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    th.set_num_threads(2)
    DQN, DoubleDQN, with_act_forward = make_dqn_classes()
    cls = DoubleDQN if ddqn else DQN
    if act_forward:
        cls = with_act_forward(cls)
    vec_cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}[vec]
    env = make_vec_env(E8GraspEnv, n_envs=n_envs, seed=seed, vec_env_cls=vec_cls)

    # One update per 4 agent steps; SB3's train_freq counts VecEnv steps (n_envs agent
    # steps each) and each round does gradient_steps updates.
    if 4 % n_envs == 0:
        train_freq, gradient_steps = 4 // n_envs, 1
    else:
        train_freq, gradient_steps = 4, n_envs
    total = 10**9  # never reached: the callback stops the run after `seconds`
    model = cls(
        "MlpPolicy",
        env,
        learning_rate=1e-4,
        buffer_size=300_000,
        learning_starts=64,
        batch_size=64,
        gamma=0.99,
        train_freq=train_freq,
        gradient_steps=gradient_steps,
        target_update_interval=1000 * 4,  # agent steps: 1000 updates
        exploration_initial_eps=1.0,
        exploration_final_eps=0.01,
        exploration_fraction=3000 * EPISODE_STEPS / total,
        policy_kwargs=dict(net_arch=list(hidden), activation_fn=th.nn.ReLU,
                           optimizer_kwargs=dict(eps=1e-7)),
        device="cpu",
        seed=seed,
        verbose=0,
    )

    class StopAfter(BaseCallback):
        def __init__(self, t0):
            super().__init__()
            self.t0 = t0

        def _on_step(self):
            return time.perf_counter() - self.t0 < seconds

    t0 = time.perf_counter()
    model.learn(total_timesteps=total, callback=StopAfter(t0), log_interval=None)
    secs = time.perf_counter() - t0
    steps, updates = model.num_timesteps, model._n_updates
    env.close()
    sizes = "-".join(str(s) for s in [env.observation_space.shape[0], *hidden,
                                       env.action_space.n])
    algo = "DQN" + (" + Double-DQN targets" if ddqn else "") + (
        ", Q forward every step" if act_forward else "")
    vname = vec_cls.__name__
    print(f"E8 end to end (SB3 {sb3.__version__} {algo}, torch {th.__version__.split('+')[0]}, "
          f"mujoco {mujoco.__version__}, {vname}), net {sizes}, {n_envs} envs: "
          f"{steps / secs:.1f} agent steps/s", flush=True)
    print(f"  (updates, net {sizes}): {updates / secs:.1f} updates/s "
          f"({steps} steps, {updates} updates in {secs:.1f} s)", flush=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--hidden", default="1024,1024", help="hidden sizes, e.g. 256,256")
    p.add_argument("--seconds", type=float, default=20.0, help="training time per run")
    p.add_argument("--envs", type=int, default=2, help="envs stepped together")
    p.add_argument("--vec", choices=["dummy", "subproc", "both"], default="dummy",
                   help="DummyVecEnv (one process), SubprocVecEnv (a process per env), "
                        "or both one after the other")
    p.add_argument("--ddqn", action="store_true",
                   help="Double-DQN targets and MSE loss (ours) instead of stock DQN's "
                        "max target and Huber loss")
    p.add_argument("--act-forward", action="store_true",
                   help="compute Q on every acting step, exploring or not (as ours does); "
                        "stock SB3 skips the forward on exploring steps")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--check", action="store_true",
                   help="print the env's spaces, first observation, the scripted lift and "
                        "a few random episodes instead of benchmarking")
    p.add_argument("--episodes", type=int, default=3, help="--check: random episodes")
    a = p.parse_args()
    if a.check:
        check(a.episodes, a.seed)
        return
    hidden = [int(h) for h in a.hidden.split(",") if h.strip()]
    if not hidden or a.envs < 1 or a.seconds <= 0:
        sys.exit("need --hidden with at least one size, --envs >= 1, --seconds > 0")
    for vec in (["dummy", "subproc"] if a.vec == "both" else [a.vec]):
        bench(hidden, a.seconds, a.envs, vec, a.ddqn, a.act_forward, a.seed)


if __name__ == "__main__":
    main()
