//! `GraspEnv`: one hand, its enabled fingers and a task, over one MuJoCo `Data`.
use super::{Env, EnvError, StepOutcome};
use crate::hand::placement::{check_arm_axes, rest_height, Placement, Servo};
use crate::hand::{Hand, HandSpec, ObsOptions, StartControl, TargetRange};
use crate::layout::{op_names, op_sign, split_output, Layout};
use crate::mujoco::{Data, GeomShape, MjError, Model, ObjKind};
use crate::task::{GoalWithoutTouch, ObjectSpec, RewardKind, Rising, Shape, Task, TaskDraw};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Object heights must rise by more than this (m) in one agent step to count as rising:
/// a resting object jitters by ~1e-6 m, which must not earn the "rising" reward.
pub const RISE_EPS: f64 = 1e-4;
/// Under `rising: record`, the object must beat its record height by this much (m): a real
/// lift raises it by about `arm_step` (1 cm) a step, while a hand squeezing a round object
/// creeps it up by a fraction of a millimetre a step.
pub const RECORD_EPS: f64 = 1e-3;

/// One MJCF actuator an action moves: each op changes its control by `op * step`.
#[derive(Debug, Clone)]
struct Member {
    actuator: usize,
    /// Control units per op: the action's step in joint units times the servo's
    /// control-per-target (1 for position servos) times the synergy weight (1 for a plain
    /// actuator) times the arm axis' sign (the arm's `+` moves the hand up).
    step: f64,
    range: [f64; 2],
}

/// `target_range: joint`: (actuator, its joint's range, servo) for every actuator on a
/// limited joint, and the control ranges they give this episode (per actuator).
type JointClamp = (Vec<(usize, [f64; 2], Servo)>, Vec<[f64; 2]>);

/// An actuator that drives a joint: (actuator, the joint's qpos and dof addresses, its
/// servo).
type Hold = (usize, usize, usize, Servo);

/// What an episode starts from: every actuator's target, the preshape's (qpos address,
/// angle) pairs, and the actuators that drive a joint.
type StartPose = (Vec<f64>, Vec<(usize, f64)>, Vec<Hold>);

/// One action of the Layout (an actuator, or a synergy of several).
#[derive(Debug, Clone)]
struct Controlled {
    members: Vec<Member>,
}

#[derive(Debug, Clone)]
struct ObjectChoice {
    spec: ObjectSpec,
    shape: GeomShape,
    density: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Hand(#[from] crate::hand::HandError),
    #[error(transparent)]
    Sim(#[from] MjError),
    #[error("task: {0}")]
    Task(String),
}

/// The grasp-and-lift environment.
pub struct GraspEnv {
    task: Task,
    layout: Layout,
    data: Data,
    rng: ChaCha8Rng,
    obs_qpos: Vec<usize>,
    obs_arm_z: Option<usize>,
    /// `arm:z_target`: the arm's z actuator, whose control is observed.
    obs_arm_target: Option<usize>,
    obs_touch: Vec<usize>,
    /// Per input `(offset, factor)`: the observation is `(raw - offset) * factor`
    /// (`task.scale_inputs`; empty otherwise, and the inputs stay raw).
    obs_affine: Vec<(f32, f32)>,
    distal: Vec<usize>,
    controlled: Vec<Controlled>,
    /// Actuator targets at the episode start (all actuators), from the preshape.
    start_targets: Vec<f64>,
    /// Preshape joints: (qpos address, angle).
    preshape_qpos: Vec<(usize, f64)>,
    /// `start_control: hold`: every actuator's start control holds its joint against
    /// gravity (computed at each reset): (actuator, its joint's qpos and dof address, servo).
    hold_start: Option<Vec<Hold>>,
    /// `target_range: joint`: see [`JointClamp`].
    joint_clamp: Option<JointClamp>,
    /// The arm's x/y controls at the episode start (shaking moves them about these).
    arm_xy_home: [f64; 2],
    arm_z_qpos: usize,
    /// The arm's z sign: qpos = sign * height.
    arm_z_sign: f64,
    arm_z_act: usize,
    /// The arm's x and y actuators, each with its control per metre of target (its
    /// servo's control-per-target times its axis' sign), for shaking.
    arm_xy_act: [(usize, f64); 2],
    object_body: usize,
    object_geom: usize,
    placement: Placement,
    objects: Vec<ObjectChoice>,
    /// The next object index when objects are taken in turn (`take_variants_in_turn`).
    in_turn: Option<usize>,
    /// A task sampler's choice for the next episode (`Env::set_next_draw`).
    next_draw: Option<TaskDraw>,
    /// What the current episode drew (`Env::episode_draw`).
    last_draw: TaskDraw,
    current: Option<usize>,
    prev_obj_z: f64,
    /// The object's record centre height this episode (for `rising: record`; moved by
    /// `reward`).
    max_obj_z: f64,
    /// Fraction of distal sensors touching after the last step (for `touch_shaping`).
    prev_touch: f64,
    t: usize,
    hold: usize,
    reached_goal: bool,
}

fn object_shape(shape: Shape, size: &[f64]) -> GeomShape {
    match shape {
        Shape::Sphere => GeomShape::Sphere { radius: size[0] },
        Shape::Cube => GeomShape::Box { half: [size[0]; 3] },
        Shape::Cuboid => GeomShape::Box {
            half: [size[0], size[1], size[2]],
        },
        Shape::Ellipsoid => GeomShape::Ellipsoid {
            radii: [size[0], size[1], size[2]],
        },
        Shape::Cylinder => GeomShape::Cylinder {
            radius: size[0],
            half_height: size[1],
        },
    }
}

impl GraspEnv {
    /// Build from a hand, its enabled fingers and a task. `model` may be shared by many
    /// envs (each clones it on its first object change).
    pub fn new(
        hand: &Hand,
        model: Arc<Model>,
        fingers: &[String],
        task: &Task,
        seed: u64,
    ) -> Result<GraspEnv, BuildError> {
        task.validate("task.").map_err(BuildError::Task)?;
        hand.check_against(&model)?;
        let spec = &hand.spec;
        let layout = hand.layout(
            fingers,
            &ObsOptions {
                touch_only: task.touch_only,
            },
            task.ops,
        )?;
        let fingers = hand.resolve_fingers(fingers)?;
        let mut data = Data::new(model.clone())?;
        let m = &*model;

        let obs = Observation::of(m, spec, &layout, task)?;
        let controlled = controls(hand, m, &layout, task)?;
        let distal = fingers
            .iter()
            .map(|f| {
                let s = &spec.fingers.get(f).expect("resolved").distal;
                Ok(m.sensor_span(m.id(ObjKind::Sensor, s)?).0)
            })
            .collect::<Result<Vec<_>, MjError>>()?;
        let (start_targets, preshape_qpos, hold) = start_pose(m, spec, task)?;
        let arm_z_joint = m.id(ObjKind::Joint, &spec.arm.z.joint)?;
        let arm_z_sign = spec.arm.z.sign;
        let [zlo, zhi] = hand.arm_height_range(m)?;
        if task.start_height.lo() < zlo || task.start_height.hi() > zhi {
            return Err(BuildError::Task(format!(
                "task.start_height: {} is outside the arm's height range [{zlo}, {zhi}] m of hand `{}`",
                task.start_height, spec.name
            )));
        }
        let object_body = m.id(ObjKind::Body, &spec.object.body)?;
        data.forward()?;
        check_arm_axes(hand, &data)?;
        let placement = Placement::new(hand, &data)?;
        let arm_xy_act = [&spec.arm.x, &spec.arm.y].map(|ja| {
            m.id(ObjKind::Actuator, &ja.actuator)
                .map(|id| (id, Servo::of(m, id).per_target() * ja.sign))
        });
        let arm_xy_act = [arm_xy_act[0].clone()?, arm_xy_act[1].clone()?];
        let objects = object_choices(spec, task)?;
        let env = GraspEnv {
            task: task.clone(),
            layout,
            obs_qpos: obs.qpos,
            obs_arm_z: obs.arm_z,
            obs_arm_target: obs.arm_target,
            obs_touch: obs.touch,
            obs_affine: obs.affine,
            distal,
            controlled,
            start_targets,
            preshape_qpos,
            joint_clamp: (spec.target_range == TargetRange::Joint).then(|| joint_clamp(m, &hold)),
            hold_start: (spec.start_control == StartControl::Hold).then_some(hold),
            arm_xy_home: [0.0; 2],
            arm_z_qpos: m.jnt_qposadr(arm_z_joint),
            arm_z_sign,
            arm_z_act: m.id(ObjKind::Actuator, &spec.arm.z.actuator)?,
            arm_xy_act,
            object_body,
            object_geom: m.id(ObjKind::Geom, &spec.object.geom)?,
            placement,
            objects,
            in_turn: None,
            next_draw: None,
            last_draw: TaskDraw::default(),
            current: None,
            prev_obj_z: 0.0,
            max_obj_z: 0.0,
            prev_touch: 0.0,
            t: 0,
            hold: 0,
            reached_goal: false,
            rng: ChaCha8Rng::seed_from_u64(seed),
            data: {
                data.forward()?;
                data
            },
        };
        Ok(env)
    }

    /// The env's RNG (episode draws), saved with a checkpoint for an exact resume.
    pub fn rng_state(&self) -> &ChaCha8Rng {
        &self.rng
    }
    pub fn set_rng_state(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    pub fn task(&self) -> &Task {
        &self.task
    }
    pub fn data(&self) -> &Data {
        &self.data
    }
    /// The simulation, mutably: for the renderer (`mjv_updateScene` needs `mjData*`).
    /// Changing the state here would bypass the env's bookkeeping; only render.
    pub fn data_mut(&mut self) -> &mut Data {
        &mut self.data
    }
    /// The object's world position.
    pub fn object_pos(&self) -> [f64; 3] {
        self.data.xpos(self.object_body)
    }
    /// Current controls of the Layout's actions (in its order; a synergy's first actuator).
    pub fn targets(&self) -> Vec<f64> {
        self.controlled
            .iter()
            .map(|c| self.data.ctrl()[c.members[0].actuator])
            .collect()
    }
    /// The table top's height under the object (world z), read from the model.
    pub fn table_z(&self) -> f64 {
        self.placement.table_z
    }
    /// Raw value of a sensor by name (for tests and diagnostics).
    pub fn sensor(&self, name: &str) -> Result<f64, MjError> {
        let m = self.data.model();
        let (adr, _) = m.sensor_span(m.id(ObjKind::Sensor, name)?);
        Ok(self.data.sensordata()[adr])
    }
    /// Label of the current episode's object.
    pub fn object_label(&self) -> String {
        self.current
            .map(|i| self.objects[i].spec.label())
            .unwrap_or_default()
    }
    /// Set an actuator target directly by name (scripted controllers in tests).
    pub fn set_target(&mut self, actuator: &str, value: f64) -> Result<(), MjError> {
        let id = self.data.model().id(ObjKind::Actuator, actuator)?;
        let r = self.data.model().actuator_ctrlrange(id);
        self.data.set_ctrl(id, value.clamp(r[0], r[1]))
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let qpos = self.data.qpos();
        let sd = self.data.sensordata();
        let mut i = 0;
        for &a in &self.obs_qpos {
            obs[i] = qpos[a] as f32;
            i += 1;
        }
        if let Some(a) = self.obs_arm_z {
            obs[i] = qpos[a] as f32;
            i += 1;
        }
        if let Some(a) = self.obs_arm_target {
            obs[i] = self.data.ctrl()[a] as f32;
            i += 1;
        }
        let clip = self.task.touch.clip;
        for &a in &self.obs_touch {
            let v = sd[a].max(0.0);
            obs[i] = if self.task.touch.binary {
                (v > 0.0) as u8 as f32
            } else {
                v.min(clip) as f32
            };
            i += 1;
        }
        for (o, &(off, f)) in obs.iter_mut().zip(&self.obs_affine) {
            *o = (*o - off) * f;
        }
    }

    /// Fraction of the enabled fingers' distal sensors that touch (0 with no fingers).
    fn distal_fraction(&self) -> f64 {
        let sd = self.data.sensordata();
        let n = self.distal.iter().filter(|&&a| sd[a] > 0.0).count();
        n as f64 / self.distal.len().max(1) as f64
    }

    fn all_distal_touch(&self) -> bool {
        let sd = self.data.sensordata();
        self.distal.iter().all(|&a| sd[a] > 0.0)
    }

    /// Reward, terminated, success for the step that just happened.
    fn reward(&mut self, z: f64) -> (f32, bool, bool) {
        let goal = self.task.goal_height;
        // Only a rise that pays moves the record, so creeping up by less than RECORD_EPS a
        // step never pays.
        let record = z > self.max_obj_z + RECORD_EPS;
        if record {
            self.max_obj_z = z;
        }
        let rising = match self.task.rising {
            Rising::Step => z > self.prev_obj_z + RISE_EPS,
            Rising::Record => record,
        };
        let touch_ok = self.task.reward != RewardKind::AllDistalTouch || self.all_distal_touch();
        if let Some(sh) = self.task.shaking.clone() {
            if z > goal {
                self.reached_goal = true;
                self.hold += 1;
                if self.hold >= sh.hold_steps && touch_ok {
                    return (10.0, true, true);
                }
                return (0.1, false, false);
            }
            self.hold = 0;
            if self.reached_goal && z < sh.above {
                return (-1.0, true, false);
            }
        } else if z > goal {
            if touch_ok {
                return (10.0, true, true);
            }
            if self.task.goal_without_touch == GoalWithoutTouch::End {
                return (0.0, true, false);
            }
        }
        match self.task.reward {
            RewardKind::Height => (z as f32, false, false),
            _ if rising && touch_ok => (0.1, false, false),
            _ => (-0.11, false, false),
        }
    }
}

impl Env for GraspEnv {
    fn layout(&self) -> &Layout {
        &self.layout
    }

    fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.in_turn = None;
    }

    fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError> {
        // The random draw is taken in turn mode too, so the other draws stay the same.
        let mut pick = self.rng.gen_range(0..self.objects.len());
        if let Some(next) = &mut self.in_turn {
            pick = *next % self.objects.len();
            *next += 1;
        }
        let mut start_z = self.task.start_height.sample(&mut self.rng);
        let (mut r, mut a) = (0.0, 0.0);
        if self.task.placement_radius > 0.0 {
            r = self.task.placement_radius * self.rng.gen::<f64>().sqrt();
            a = self.rng.gen::<f64>() * std::f64::consts::TAU;
        }
        // A sampler's choice replaces the draws above; they are still taken, so the
        // env's RNG stream stays the one it would be without a sampler.
        if let Some(d) = self.next_draw.take() {
            if let Some(o) = d.object.filter(|&o| o < self.objects.len()) {
                pick = o;
            }
            start_z = d.start_height.unwrap_or(start_z);
            r = d.placement_distance.unwrap_or(r);
        }
        self.last_draw = TaskDraw {
            object: Some(pick),
            start_height: Some(start_z),
            placement_distance: Some(r),
        };
        let (dx, dy) = if self.task.placement_radius > 0.0 || r > 0.0 {
            (r * a.cos(), r * a.sin())
        } else {
            (0.0, 0.0)
        };
        self.data.reset()?;
        if self.current != Some(pick) {
            let o = &self.objects[pick];
            let (g, shape, density) = (self.object_geom, o.shape, o.density);
            self.data
                .model_mut()
                .set_geom_shape(g, shape, Some(density))?;
            self.data.set_const()?;
            self.current = Some(pick);
        }
        let z = rest_height(self.placement.table_z, &self.objects[pick].shape);
        let [hx, hy] = self.placement.home;
        let arm_q = self.arm_z_qpos;
        let arm_qpos = self.arm_z_sign * start_z;
        let preshape = self.preshape_qpos.clone();
        {
            let q = self.data.qpos_mut();
            self.placement.place(q, [hx + dx, hy + dy, z]);
            q[arm_q] = arm_qpos;
            for (adr, v) in preshape {
                q[adr] = v;
            }
        }
        for (a, &t) in self.start_targets.clone().iter().enumerate() {
            self.data.set_ctrl(a, t)?;
        }
        let rz = self.data.model().actuator_ctrlrange(self.arm_z_act);
        self.data
            .set_ctrl(self.arm_z_act, arm_qpos.clamp(rz[0], rz[1]))?;
        self.data.forward()?;
        if let Some(hold) = &self.hold_start {
            // Each control holds its joint where it starts, against gravity.
            for &(a, qadr, dadr, servo) in hold {
                let (q, f) = (self.data.qpos()[qadr], self.data.qfrc_bias()[dadr]);
                let r = self.data.model().actuator_ctrlrange(a);
                self.data.set_ctrl(a, servo.hold(q, f).clamp(r[0], r[1]))?;
            }
        }
        if let Some((limited, ranges)) = &mut self.joint_clamp {
            // The controls that hold each joint at its limits, with the bias force of the
            // start pose under `hold` (none otherwise).
            for &(a, [lo, hi], servo) in limited.iter() {
                let f = match &self.hold_start {
                    Some(h) => h
                        .iter()
                        .find(|x| x.0 == a)
                        .map_or(0.0, |x| self.data.qfrc_bias()[x.2]),
                    None => 0.0,
                };
                let (c0, c1) = (servo.hold(lo, f), servo.hold(hi, f));
                let r = self.data.model().actuator_ctrlrange(a);
                let (l, h) = (c0.min(c1).max(r[0]), c0.max(c1).min(r[1]));
                ranges[a] = if l <= h { [l, h] } else { r };
            }
        }
        let ctrl = self.data.ctrl();
        self.arm_xy_home = self.arm_xy_act.map(|(a, _)| ctrl[a]);
        // Let the coupled joints and the object settle (0.1 s) before the first observation.
        self.data.step_n(50)?;
        self.t = 0;
        self.hold = 0;
        self.reached_goal = false;
        self.prev_obj_z = self.data.xpos(self.object_body)[2];
        self.max_obj_z = self.prev_obj_z;
        self.prev_touch = self.distal_fraction();
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, actions: &[usize], obs: &mut [f32]) -> Result<StepOutcome, EnvError> {
        let ops = self.layout.ops;
        for &a in actions {
            let g = a / ops;
            let Some(c) = self.controlled.get(g) else {
                return Err(EnvError::Other(format!(
                    "action {a} out of range (layout has {} outputs)",
                    self.layout.n_outputs()
                )));
            };
            let sign = op_sign(op_names(ops)[a % ops]).expect("valid op");
            for m in &c.members {
                let cur = self.data.ctrl()[m.actuator];
                let r = match &self.joint_clamp {
                    Some((_, ranges)) => ranges[m.actuator],
                    None => m.range,
                };
                self.data
                    .set_ctrl(m.actuator, (cur + sign * m.step).clamp(r[0], r[1]))?;
            }
        }
        if let Some(sh) = &self.task.shaking {
            if self.data.xpos(self.object_body)[2] > sh.above && self.t.is_multiple_of(sh.period) {
                let amp = sh.amplitude;
                // The arm's x/y targets jump to their episode-start target plus the noise.
                for ((a, per_m), home) in self.arm_xy_act.into_iter().zip(self.arm_xy_home) {
                    let noise = self.rng.gen_range(-amp..=amp);
                    self.data.set_ctrl(a, home + per_m * noise)?;
                }
            }
        }
        let report = self.data.step_n(self.task.substeps)?;
        self.t += 1;
        let z = self.data.xpos(self.object_body)[2];
        let unstable =
            report.unstable() || !z.is_finite() || self.data.qpos().iter().any(|v| !v.is_finite());
        let (mut reward, terminated, success) = if unstable {
            (0.0, false, false)
        } else {
            self.reward(z)
        };
        if self.task.touch_shaping > 0.0 && !unstable {
            let now = self.distal_fraction();
            reward += (self.task.touch_shaping * (now - self.prev_touch)) as f32;
            self.prev_touch = now;
        }
        self.prev_obj_z = z;
        self.write_obs(obs);
        let truncated = !terminated && (unstable || self.t >= self.task.steps);
        Ok(StepOutcome {
            reward,
            terminated,
            truncated,
            success,
            unstable,
        })
    }

    fn set_next_draw(&mut self, draw: TaskDraw) {
        self.next_draw = Some(draw);
    }

    fn episode_draw(&self) -> TaskDraw {
        self.last_draw
    }

    fn episode_label(&self) -> Option<String> {
        Some(self.object_label())
    }

    fn take_variants_in_turn(&mut self, i: usize, k: usize) {
        self.in_turn = Some(i * self.objects.len() / k.max(1));
    }

    fn variants_in_turn(&self) -> bool {
        self.in_turn.is_some()
    }
}

/// Name of the output that applies `op` to `actuator` (scripted controllers).
pub fn output_for(layout: &Layout, actuator: &str, op: &str) -> Option<usize> {
    layout
        .outputs
        .iter()
        .position(|o| split_output(o) == Some((actuator, op)))
}

/// Where each input of the layout is read: joint and arm positions (qpos addresses),
/// touch sensors, and the affine map onto [0, 1] of `task.scale_inputs`.
struct Observation {
    qpos: Vec<usize>,
    arm_z: Option<usize>,
    arm_target: Option<usize>,
    touch: Vec<usize>,
    affine: Vec<(f32, f32)>,
}

impl Observation {
    fn of(m: &Model, spec: &HandSpec, layout: &Layout, task: &Task) -> Result<Self, MjError> {
        let mut obs_qpos = Vec::new();
        let mut obs_arm_z = None;
        let mut obs_arm_target = None;
        let mut obs_touch = Vec::new();
        let mut obs_affine = Vec::new();
        // (lo, hi) -> (offset, factor) mapping [lo, hi] onto [0, 1].
        let unit = |[lo, hi]: [f64; 2]| {
            if hi > lo {
                (lo as f32, 1.0 / (hi - lo) as f32)
            } else {
                (0.0, 1.0) // an unlimited joint: left raw
            }
        };
        for name in &layout.inputs {
            if let Some(j) = name.strip_prefix("joint:") {
                let id = m.id(ObjKind::Joint, j)?;
                obs_qpos.push(m.jnt_qposadr(id));
                obs_affine.push(unit(m.jnt_range(id)));
            } else if name == "arm:z" {
                let id = m.id(ObjKind::Joint, &spec.arm.z.joint)?;
                obs_arm_z = Some(m.jnt_qposadr(id));
                obs_affine.push(unit(m.jnt_range(id)));
            } else if name == "arm:z_target" {
                let id = m.id(ObjKind::Actuator, &spec.arm.z.actuator)?;
                obs_arm_target = Some(id);
                obs_affine.push(unit(m.actuator_ctrlrange(id)));
            } else if let Some(s) = name.strip_prefix("touch:") {
                obs_touch.push(m.sensor_span(m.id(ObjKind::Sensor, s)?).0);
                let clip = if task.touch.binary {
                    1.0
                } else {
                    task.touch.clip
                };
                obs_affine.push(unit([0.0, clip]));
            }
        }
        if !task.scale_inputs {
            obs_affine.clear(); // raw inputs: write_obs applies nothing
        }
        Ok(Observation {
            qpos: obs_qpos,
            arm_z: obs_arm_z,
            arm_target: obs_arm_target,
            touch: obs_touch,
            affine: obs_affine,
        })
    }
}

/// Each actuator of the layout as the MJCF actuators it moves (a synergy's members), with
/// the control step of one `+`/`-` op.
fn controls(
    hand: &Hand,
    m: &Model,
    layout: &Layout,
    task: &Task,
) -> Result<Vec<Controlled>, MjError> {
    let spec = &hand.spec;
    let joint_step = task.joint_step.unwrap_or(spec.joint_step);
    let arm_step = task.arm_step.unwrap_or(spec.arm_step);
    let mut controlled = Vec::new();
    for a in layout.actuators() {
        let (step, sign) = if a == spec.arm.z.actuator {
            (arm_step, spec.arm.z.sign)
        } else {
            (joint_step, 1.0)
        };
        let members = hand
            .action_members(&a)
            .into_iter()
            .map(|(name, weight)| {
                let id = m.id(ObjKind::Actuator, &name)?;
                Ok(Member {
                    actuator: id,
                    step: step * Servo::of(m, id).per_target() * weight * sign,
                    range: m.actuator_ctrlrange(id),
                })
            })
            .collect::<Result<Vec<_>, MjError>>()?;
        controlled.push(Controlled { members });
    }
    Ok(controlled)
}

/// What each episode starts from: every actuator's target (its joint's preshape angle
/// or reference position, clamped into range), the preshape's qpos, and the actuators
/// that drive a joint (for `start_control: hold` and `target_range: joint`).
fn start_pose(m: &Model, spec: &HandSpec, task: &Task) -> Result<StartPose, BuildError> {
    let mut preshape = spec.preshape.clone();
    preshape.extend(task.preshape.iter().map(|(k, v)| (k.clone(), *v)));
    let mut start_targets = vec![0.0; m.nu()];
    // Every actuator starts at its joint's reference position, clamped into range.
    let qpos0 = m.qpos0().to_vec();
    let mut preshape_qpos = Vec::new();
    for (j, angle) in &preshape {
        let jid = m
            .id(ObjKind::Joint, j)
            .map_err(|_| BuildError::Task(format!("task.preshape: unknown joint `{j}`")))?;
        if !angle.is_finite() {
            return Err(BuildError::Task(format!(
                "task.preshape.{j}: not a finite number"
            )));
        }
        preshape_qpos.push((m.jnt_qposadr(jid), *angle));
    }
    // The joint each actuator drives (by its transmission) starts at its preshape
    // angle or its reference position; so does the actuator's target.
    let mut hold = Vec::new();
    for (a, target) in start_targets.iter_mut().enumerate() {
        let r = m.actuator_ctrlrange(a);
        let joint = m.actuator_joint(a);
        let v = match joint {
            Some(j) => {
                let name = m.name(ObjKind::Joint, j).unwrap_or_default();
                match preshape.get(&name) {
                    Some(v) => *v,
                    None => qpos0[m.jnt_qposadr(j)],
                }
            }
            None => 0.0,
        };
        *target = v.clamp(r[0], r[1]);
        if let Some(j) = joint {
            hold.push((a, m.jnt_qposadr(j), m.jnt_dofadr(j), Servo::of(m, a)));
        }
    }
    Ok((start_targets, preshape_qpos, hold))
}

/// The objects a task draws from, each with its shape's size (the task's, else the
/// hand's default) and density.
fn object_choices(spec: &HandSpec, task: &Task) -> Result<Vec<ObjectChoice>, BuildError> {
    let mut objects = Vec::new();
    for o in task.object.options() {
        let (size, density) = match &o {
            ObjectSpec::Shape(_) => (None, None),
            ObjectSpec::Sized { size, density, .. } => (size.clone(), *density),
        };
        let shape = o.shape();
        let size = match size {
            Some(s) => s,
            None => spec.object_sizes.get(&shape).cloned().ok_or_else(|| {
                BuildError::Task(format!(
                    "task.object: hand `{}` has no default size for {}; give `size:`",
                    spec.name,
                    shape.name()
                ))
            })?,
        };
        objects.push(ObjectChoice {
            spec: o.clone(),
            shape: object_shape(shape, &size),
            density: density.unwrap_or(spec.object_density),
        });
    }
    Ok(objects)
}

/// `target_range: joint`: the actuators on limited joints with their joint's range and
/// servo, and every actuator's control range.
fn joint_clamp(m: &Model, hold: &[Hold]) -> JointClamp {
    let limited = hold
        .iter()
        .filter_map(|&(a, _, _, servo)| {
            let j = m.actuator_joint(a)?;
            m.jnt_limited(j).then(|| (a, m.jnt_range(j), servo))
        })
        .collect();
    (
        limited,
        (0..m.nu()).map(|a| m.actuator_ctrlrange(a)).collect(),
    )
}

/// `n` grasp envs of one hand, fingers and task, sharing one loaded model; each seeded
/// from `seed`, its index and the first episode, so a resumed run draws fresh episodes.
pub fn build_envs(
    hand: &Hand,
    fingers: &[String],
    task: &Task,
    n: usize,
    seed: u64,
    first_episode: u64,
) -> anyhow::Result<Vec<GraspEnv>> {
    let model = Arc::new(hand.load_model()?);
    (0..n)
        .map(|i| {
            let env_seed = seed
                ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(i as u64 + 1))
                ^ first_episode.rotate_left(32);
            GraspEnv::new(hand, model.clone(), fingers, task, env_seed).map_err(anyhow::Error::from)
        })
        .collect()
}
