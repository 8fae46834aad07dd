//! Hands from elsewhere: what the env reads from a hand file and its MJCF instead of
//! assuming it (the object's joints, the table top, the arm's axes and signs, synergies,
//! start controls that hold against gravity), and the errors a wrong hand file gives.
//! ADROIT's model is the one fetched by `scripts/fetch-models`; the MPL and the gripper
//! are ours.
mod common;
use common::{cli, fingers};
use curriculum::env::{Env, GraspEnv};
use curriculum::hand::placement::{Placement, Servo};
use curriculum::hand::Hand;
use curriculum::layout::Layout;
use curriculum::mujoco::{Data, Model, ObjKind};
use curriculum::task::Task;
use curriculum::task::{ObjectChoice, ObjectSpec, Shape, ValueOrRange};
use std::sync::Arc;

fn adroit() -> Hand {
    Hand::by_name("adroit").unwrap_or_else(|e| {
        panic!("the ADROIT hand does not load ({e}); fetch its model first: scripts/fetch-models")
    })
}

fn adroit_task(start: f64) -> Task {
    Task {
        object: ObjectChoice::One(ObjectSpec::Shape(Shape::Sphere)),
        start_height: ValueOrRange::Value(start),
        goal_height: 0.15,
        steps: 150,
        ..Task::default()
    }
}

/// ADROIT's thumb + index env on the ball from `start` (seed 1), reset: the env, its
/// Layout and the first observation.
fn adroit_pinch(hand: &Hand, start: f64) -> (GraspEnv, Layout, Vec<f32>) {
    let model = Arc::new(hand.load_model().unwrap());
    let mut e = GraspEnv::new(
        hand,
        model,
        &fingers(&["thumb", "index"]),
        &adroit_task(start),
        1,
    )
    .unwrap();
    let l = e.layout().clone();
    let mut obs = vec![0.0; l.n_inputs()];
    e.reset(&mut obs).unwrap();
    (e, l, obs)
}

fn qpos(e: &GraspEnv, joint: &str) -> f64 {
    let m = e.data().model();
    e.data().qpos()[m.jnt_qposadr(m.id(ObjKind::Joint, joint).unwrap())]
}

/// A copy of `models/<hand>.hand.yaml` with `edit` applied, in a temp dir, its `model:`
/// pointing at the real MJCF; the load error's text.
fn load_edited(hand: &str, edit: impl Fn(String) -> String) -> String {
    let h = Hand::by_name(hand).unwrap();
    let text = std::fs::read_to_string(&h.path).unwrap();
    let model = h.model_path.canonicalize().unwrap();
    let text = text.replacen(
        &format!("model: {}", h.spec.model),
        &format!("model: {}", model.display()),
        1,
    );
    let edited = edit(text.clone());
    assert_ne!(edited, text, "the edit changed nothing");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("edited.hand.yaml");
    std::fs::write(&p, edited).unwrap();
    match Hand::load(&p) {
        Ok(_) => panic!("the edited hand file loaded"),
        Err(e) => e.to_string(),
    }
}

fn assert_has(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{p}` missing from: {msg}");
    }
}

#[test]
fn every_hand_loads_and_reads_its_table_top_from_the_model() {
    for (name, want_object) in [("gripper", true), ("mpl", true), ("adroit", false)] {
        let hand = Hand::by_name(name).unwrap();
        let model = Arc::new(hand.load_model().unwrap());
        let mut d = Data::new(model).unwrap();
        d.forward().unwrap();
        let p = Placement::new(&hand, &d).unwrap();
        // Every table top is at z = 0 (ADROIT's is a box from -0.05 to 0 in body `table`).
        assert_eq!(p.table_z, 0.0, "{name}");
        assert_eq!(
            matches!(p.dofs, curriculum::hand::placement::ObjectDofs::Free { .. }),
            want_object,
            "{name}: a free joint"
        );
    }
}

#[test]
fn adroit_ball_is_placed_on_the_table_by_its_slide_joints() {
    let hand = adroit();
    let model = Arc::new(hand.load_model().unwrap());
    for (shape, half) in [(Shape::Sphere, 0.035), (Shape::Cube, 0.03)] {
        let mut task = adroit_task(0.12);
        task.object = ObjectChoice::One(ObjectSpec::Shape(shape));
        task.placement_radius = 0.02;
        let mut e = GraspEnv::new(
            &hand,
            model.clone(),
            &fingers(&["thumb", "index"]),
            &task,
            3,
        )
        .unwrap();
        let mut obs = vec![0.0; e.layout().n_inputs()];
        let mut moved = 0.0f64;
        for _ in 0..5 {
            e.reset(&mut obs).unwrap();
            let p = e.object_pos();
            // Dropped from 0.5 mm above the table top onto it; within the radius.
            assert!((p[2] - half).abs() < 0.002, "{shape:?} rests at {p:?}");
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!(r <= 0.0201, "{shape:?} placed {r} m from home");
            moved = moved.max(r);
            // The slides carry the position (the body sits at (0, 0, 0.035) in the MJCF;
            // `xpos` is one physics step behind `qpos`).
            assert!((qpos(&e, "OBJTz") - (p[2] - 0.035)).abs() < 1e-4);
        }
        assert!(moved > 0.005, "placement_radius moves the ball: {moved}");
    }
}

#[test]
fn adroit_arm_holds_its_start_height_and_steps_by_arm_step() {
    let hand = adroit();
    for start in [0.1, 0.16] {
        let (mut e, l, mut obs) = adroit_pinch(&hand, start);
        let keep = l.output_index("A_ARTy:0").unwrap();
        for _ in 0..25 {
            e.step(&[keep], &mut obs).unwrap();
        }
        // Held against the arm's 4.9 kg (a control equal to the height would let it sink
        // 24 cm, to the bottom of its range).
        let z = qpos(&e, "ARTy");
        assert!((z - start).abs() < 0.005, "start {start}: ARTy {z}");
        // `arm:z` observes it.
        let i = l.input_index("arm:z").unwrap();
        assert!((obs[i] as f64 - z).abs() < 1e-6);
        let down = l.output_index("A_ARTy:-").unwrap();
        for _ in 0..3 {
            e.step(&[down], &mut obs).unwrap();
        }
        for _ in 0..40 {
            e.step(&[keep], &mut obs).unwrap();
        }
        // Each step moves the arm's target by the hand's arm_step (its control by 0.4 of it).
        let dz = z - qpos(&e, "ARTy");
        let want = 3.0 * hand.spec.arm_step;
        assert!(
            (dz - want).abs() < 0.2 * want,
            "start {start}: 3 steps down moved {dz} m"
        );
    }
}

#[test]
fn a_synergy_moves_every_actuator_it_lists_and_a_joint_action_only_its_own() {
    let (mut e, l, mut obs) = adroit_pinch(&adroit(), 0.15);
    let ctrl = |e: &GraspEnv, a: &str| {
        let m = e.data().model();
        e.data().ctrl()[m.id(ObjKind::Actuator, a).unwrap()]
    };
    let names = ["A_FFJ3", "A_FFJ2", "A_FFJ1", "A_FFJ0", "A_THJ4", "A_THJ3"];
    let before: Vec<f64> = names.iter().map(|a| ctrl(&e, a)).collect();
    e.step(&[l.output_index("index_close:+").unwrap()], &mut obs)
        .unwrap();
    e.step(&[l.output_index("thumb_close:+").unwrap()], &mut obs)
        .unwrap();
    e.step(&[l.output_index("A_FFJ3:-").unwrap()], &mut obs)
        .unwrap();
    let d: Vec<f64> = names
        .iter()
        .zip(&before)
        .map(|(a, b)| ((ctrl(&e, a) - b) * 1e6).round() / 1e6)
        .collect();
    // joint_step 0.05 rad; thumb_close = {A_THJ4: 1, A_THJ3: -0.8}; the abduction alone.
    assert_eq!(d, vec![-0.05, 0.05, 0.05, 0.05, 0.05, -0.04]);
    // The Layout names the synergy as one actuator group.
    assert_eq!(
        l.actuators(),
        vec!["thumb_close", "A_FFJ3", "index_close", "A_ARTy"]
    );
}

#[test]
fn servo_targets_and_holds_follow_gain_and_bias() {
    let m = Model::from_xml_str(
        r#"<mujoco><worldbody><body><joint name="j" type="slide"/><geom size="0.1" mass="1"/></body></worldbody>
        <actuator><position name="p" joint="j" kp="10"/>
        <general name="g" joint="j" gainprm="500" biastype="affine" biasprm="0 -200 0"/>
        <motor name="m" joint="j"/></actuator></mujoco>"#,
    )
    .unwrap();
    let p = Servo::of(&m, 0);
    assert_eq!(p.per_target(), 1.0);
    assert_eq!(p.hold(0.3, 0.0), 0.3);
    let g = Servo::of(&m, 1);
    assert_eq!(g.per_target(), 0.4);
    // Holding q = 0.1 against 48 N: 500 c - 200 * 0.1 = 48.
    assert!((g.hold(0.1, 48.0) - 0.136).abs() < 1e-12);
    let motor = Servo::of(&m, 2);
    assert_eq!(motor.per_target(), 1.0);
    assert_eq!(
        motor.hold(0.2, 3.0),
        3.0,
        "a motor's hold is the force itself"
    );
}

#[test]
fn hand_file_mistakes_name_the_file_the_key_and_the_mjcf_name() {
    // A missing joint.
    let msg = load_edited("adroit", |t| {
        t.replacen("joints: [FFJ3, FFJ2", "joints: [FFJ3, FFJ9", 1)
    });
    assert_has(&msg, &["edited.hand.yaml", "FFJ9", "fingers.index.joints"]);
    // An actuator on another finger's joint.
    let msg = load_edited("adroit", |t| {
        t.replacen(
            "actuators: [A_FFJ3, index_close]",
            "actuators: [A_MFJ3, index_close]",
            1,
        )
    });
    assert_has(
        &msg,
        &[
            "edited.hand.yaml",
            "fingers.index.actuators",
            "A_MFJ3",
            "MFJ3",
        ],
    );
    // A synergy member on another finger's joint.
    let msg = load_edited("adroit", |t| {
        t.replacen(
            "index_close: {A_FFJ2: 1.0, A_FFJ1: 1.0, A_FFJ0: 1.0}",
            "index_close: {A_FFJ2: 1.0, A_FFJ1: 1.0, A_RFJ0: 1.0}",
            1,
        )
    });
    assert_has(&msg, &["synergy `index_close`", "A_RFJ0", "RFJ0"]);
    // A sensor that is not a touch sensor.
    let msg = load_edited("adroit", |t| {
        t.replacen(
            "touch: [ST_Tch_ffproximal,",
            "touch: [Sjp_FFJ2, ST_Tch_ffproximal,",
            1,
        )
    });
    assert_has(
        &msg,
        &[
            "edited.hand.yaml",
            "fingers.index.touch",
            "Sjp_FFJ2",
            "not a touch sensor",
        ],
    );
    // The slide that moves the hand forward given as the one that lifts it: the error
    // names the one that does.
    let msg = load_edited("adroit", |t| {
        t.replacen(
            "z: {joint: ARTy, actuator: A_ARTy}",
            "z: {joint: ARTz, actuator: A_ARTz}",
            1,
        )
    });
    assert_has(
        &msg,
        &[
            "edited.hand.yaml",
            "arm.z",
            "ARTz",
            "`ARTy` moves it along z",
        ],
    );
    // A wrong sign.
    let msg = load_edited("adroit", |t| {
        t.replacen(
            "x: {joint: ARTx, actuator: A_ARTx, sign: -1}",
            "x: {joint: ARTx, actuator: A_ARTx}",
            1,
        )
    });
    assert_has(&msg, &["arm.x", "ARTx", "sign -1"]);
    // An arm actuator on the wrong joint.
    let msg = load_edited("adroit", |t| {
        t.replacen(
            "z: {joint: ARTy, actuator: A_ARTy}",
            "z: {joint: ARTy, actuator: A_ARRy}",
            1,
        )
    });
    assert_has(&msg, &["arm.z.actuator", "A_ARRy", "ARRy"]);
    // One of the ball's slides named as a free joint.
    let msg = load_edited("adroit", |t| {
        t.replacen(
            "object: {body: Object, geom: sphere}",
            "object: {body: Object, geom: sphere, joint: OBJTx}",
            1,
        )
    });
    assert_has(
        &msg,
        &["object.joint", "OBJTx", "slide", "not a free joint"],
    );
    // On our own MPL, too: a touch sensor list holding an actuator name.
    let msg = load_edited("mpl", |t| {
        t.replacen("touch: [S_index_proximal", "touch: [A_index_MCP", 1)
    });
    assert_has(&msg, &["fingers.index.touch", "A_index_MCP"]);
}

/// A tiny scene of ours: a slide-only arm, a box shelf above a floor plane and an
/// object on three slides with the given axes; the hand file is written beside it.
fn tiny(object_axes: [&str; 3], table: &str) -> (tempfile::TempDir, Result<Hand, String>) {
    let dir = tempfile::tempdir().unwrap();
    let xml = format!(
        r#"<mujoco>
  <compiler autolimits="true"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <geom name="shelf" type="box" size="0.2 0.2 0.05" pos="0 0 0.25"/>
    <body name="arm" pos="0 0 0.6">
      <joint name="ax" type="slide" axis="1 0 0" range="-0.2 0.2"/>
      <joint name="ay" type="slide" axis="0 1 0" range="-0.2 0.2"/>
      <joint name="az" type="slide" axis="0 0 1" range="-0.2 0.2"/>
      <geom size="0.02" mass="1"/>
      <body name="finger">
        <joint name="f" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.1" size="0.01" mass="0.1"/>
        <site name="tip" pos="0 0 -0.1" size="0.01"/>
      </body>
    </body>
    <body name="obj" pos="0 0 0.33">
      <joint name="ox" type="slide" axis="{}"/>
      <joint name="oy" type="slide" axis="{}"/>
      <joint name="oz" type="slide" axis="{}"/>
      <geom name="obj" type="sphere" size="0.03" mass="0.1"/>
    </body>
  </worldbody>
  <actuator>
    <position name="A_ax" joint="ax" kp="100"/>
    <position name="A_ay" joint="ay" kp="100"/>
    <position name="A_az" joint="az" kp="100"/>
    <position name="A_f" joint="f" kp="1"/>
  </actuator>
  <sensor><touch name="T_tip" site="tip"/></sensor>
</mujoco>"#,
        object_axes[0], object_axes[1], object_axes[2]
    );
    std::fs::write(dir.path().join("tiny.xml"), xml).unwrap();
    let yaml = format!(
        "name: tiny\nmodel: tiny.xml\narm:\n  z: {{joint: az, actuator: A_az}}\n  x: {{joint: ax, actuator: A_ax}}\n  y: {{joint: ay, actuator: A_ay}}\nobject: {{body: obj, geom: obj}}\n{table}joint_step: 0.05\narm_step: 0.01\nobject_sizes: {{sphere: [0.03]}}\nobject_density: 500\ncheck: {{fingers: [f], close: [A_f], close_steps: 1}}\nfingers:\n  f: {{joints: [f], actuators: [A_f], touch: [T_tip], distal: T_tip}}\n"
    );
    let p = dir.path().join("tiny.hand.yaml");
    std::fs::write(&p, yaml).unwrap();
    let h = Hand::load(&p).map_err(|e| e.to_string());
    (dir, h)
}

fn table_z(hand: &Hand) -> f64 {
    let mut d = Data::new(Arc::new(hand.load_model().unwrap())).unwrap();
    d.forward().unwrap();
    Placement::new(hand, &d).unwrap().table_z
}

#[test]
fn table_top_is_the_highest_static_surface_under_the_object_unless_named() {
    let (_dir, h) = tiny(["1 0 0", "0 1 0", "0 0 1"], "");
    let h = h.unwrap();
    // The shelf's top (0.25 + 0.05), not the floor.
    assert!((table_z(&h) - 0.30).abs() < 1e-12, "{}", table_z(&h));
    let (_dir, h) = tiny(["1 0 0", "0 1 0", "0 0 1"], "table: {geom: floor}\n");
    assert_eq!(table_z(&h.unwrap()), 0.0);
    // The object placed on it by its slides.
    let (_dir, h) = tiny(["0 1 0", "0 0 1", "1 0 0"], "");
    let h = h.unwrap();
    let task = Task {
        object: ObjectChoice::One(ObjectSpec::Shape(Shape::Sphere)),
        start_height: ValueOrRange::Value(0.0),
        goal_height: 0.5,
        ..Task::default()
    };
    let model = Arc::new(h.load_model().unwrap());
    let mut e = GraspEnv::new(&h, model, &fingers(&["f"]), &task, 1).unwrap();
    let mut obs = vec![0.0; e.layout().n_inputs()];
    e.reset(&mut obs).unwrap();
    let p = e.object_pos();
    assert!((p[2] - 0.33).abs() < 0.002, "resting on the shelf: {p:?}");
    // A named table that is not under the object, and slides that are not orthogonal.
    let (_dir, h) = tiny(["1 0 0", "0 1 0", "0 0 1"], "table: {body: arm}\n");
    assert_has(
        &h.unwrap_err(),
        &["table.body", "`arm`", "no box or plane geom"],
    );
    let (_dir, h) = tiny(["1 0 0", "1 1 0", "0 0 1"], "");
    assert_has(
        &h.unwrap_err(),
        &["object.body", "`ox`", "`oy`", "not orthogonal"],
    );
}

#[test]
fn env_check_adroit_lifts_with_two_and_with_three_fingers() {
    let (code, out) = cli(&["env", "check", "adroit"]);
    assert_eq!(code, 0, "{out}");
    assert_has(
        &out,
        &[
            "scripted lift with fingers [thumb, index]:",
            "scripted lift with fingers [thumb, index, middle]:",
        ],
    );
    assert_eq!(out.matches("LIFTED").count(), 2, "{out}");
}

#[test]
fn a_missing_third_party_model_says_how_to_fetch_it() {
    let h = adroit();
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(&h.path).unwrap();
    let p = dir.path().join("adroit.hand.yaml");
    std::fs::write(&p, text).unwrap();
    let msg = Hand::load(&p).unwrap_err().to_string();
    assert_has(
        &msg,
        &[
            "adroit_relocate.xml",
            "is not there",
            "scripts/fetch-models adroit",
        ],
    );
}

#[test]
fn adroit_arm_target_stays_within_the_arm_range_so_up_undoes_down() {
    let hand = adroit();
    let (mut e, l, mut obs) = adroit_pinch(&hand, 0.1);
    let [down, keep, up] = ["A_ARTy:-", "A_ARTy:0", "A_ARTy:+"].map(|o| l.output_index(o).unwrap());
    // Far more `-` than the 5 steps to the bottom of ARTy's range (0)...
    for _ in 0..30 {
        e.step(&[down], &mut obs).unwrap();
    }
    let bottom = qpos(&e, "ARTy");
    assert!(
        bottom < 0.03,
        "at the bottom (fingertips on the table): {bottom}"
    );
    // ...then 5 `+` lift the arm 5 steps (10 cm), as if the extra 25 `-` were not there.
    for _ in 0..5 {
        e.step(&[up], &mut obs).unwrap();
    }
    for _ in 0..40 {
        e.step(&[keep], &mut obs).unwrap();
    }
    let dz = qpos(&e, "ARTy") - bottom;
    let want = 5.0 * hand.spec.arm_step;
    assert!((dz - want).abs() < 0.25 * want, "5 up moved {dz} m");
}

#[test]
fn adroit_observes_its_arm_target_which_leads_the_lagging_arm() {
    let hand = adroit();
    let (mut e, l, mut obs) = adroit_pinch(&hand, 0.16);
    let (z, target) = (
        l.input_index("arm:z").unwrap(),
        l.input_index("arm:z_target").unwrap(),
    );
    assert_eq!(target, z + 1, "arm:z_target follows arm:z: {:?}", l.inputs);
    let act = {
        let m = e.data().model();
        m.id(ObjKind::Actuator, &hand.spec.arm.z.actuator).unwrap()
    };
    // The input is the arm's control, raw (this task does not scale inputs).
    assert!((obs[target] as f64 - e.data().ctrl()[act]).abs() < 1e-6);
    let down = l.output_index("A_ARTy:-").unwrap();
    let (z0, t0) = (obs[z], obs[target]);
    e.step(&[down], &mut obs).unwrap();
    // One `-`: the target drops by a whole step at once (0.4 control units per metre of
    // ADROIT's arm), while the arm itself has hardly started to move.
    let dt = t0 - obs[target];
    let want = (hand.spec.arm_step * Servo::of(e.data().model(), act).per_target()) as f32;
    assert!((dt - want).abs() < 1e-4, "target moved {dt}, want {want}");
    assert!(
        z0 - obs[z] < 0.25 * hand.spec.arm_step as f32,
        "arm moved {}",
        z0 - obs[z]
    );
    // The MPL and the gripper do not observe it: their layouts are unchanged.
    for name in ["mpl", "gripper"] {
        let h = Hand::by_name(name).unwrap();
        let f: Vec<String> = h.spec.check.fingers.clone();
        let l = h.layout(&f, &Default::default(), 3).unwrap();
        assert!(
            l.input_index("arm:z_target").is_none(),
            "{name}: {:?}",
            l.inputs
        );
    }
}
