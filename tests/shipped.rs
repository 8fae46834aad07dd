//! The shipped example checkpoint loads, fits today's MPL hand, still lifts the cube
//! greedily, and can be grafted: what README promises straight after cloning.
use curriculum::checkpoint::{Checkpoint, Expect};
use curriculum::hand::{Hand, ObsOptions};
use std::path::Path;

fn shipped() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("checkpoints/examples/mpl_e8_thumb_index.safetensors")
}

#[test]
fn shipped_e8_checkpoint_fits_the_hand_and_lifts() {
    let hand = Hand::by_name("mpl").unwrap();
    let layout = hand
        .layout(&["thumb".into(), "index".into()], &ObsOptions::default(), 3)
        .unwrap();
    let ck = Checkpoint::load_expect(
        &shipped(),
        &Expect {
            layout: Some(&layout),
            hand: Some("mpl"),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(
        (ck.meta.layout.n_inputs(), ck.meta.layout.n_outputs()),
        (15, 21)
    );
    let r = curriculum::pipeline::eval::evaluate(
        &shipped(),
        None,
        |t| t.placement_radius = 0.005,
        Default::default(),
        6,
        99,
        2,
    )
    .unwrap();
    assert!(
        r.success_rate >= 5.0 / 6.0,
        "the shipped policy should still lift: {r:?}"
    );
    let child = curriculum::surgery::graft_to_fingers(
        &ck,
        &hand,
        &["thumb".into(), "index".into(), "middle".into()],
        curriculum::surgery::Init::Copy,
        "test",
        None,
    )
    .unwrap()
    .unwrap();
    assert_eq!(child.meta.layout.n_inputs(), 21);
}

/// E13 -> E14 without training: grafting the middle finger (`copy`) onto the shipped
/// simultaneous-mode E8 net gives a three-finger lift with all three fingertips on the
/// cube, because the middle finger's Q-values equal the index's and, with one argmax per
/// actuator, it closes whenever the index does. The single-mode E8 net, grafted the same
/// way, never moves the middle finger (the argmax prefers the index's copy), so its lift
/// fails the three-fingertip reward.
#[test]
fn grafted_simultaneous_e8_lifts_with_three_fingertips_and_single_mode_does_not() {
    use curriculum::env::task::RewardKind;
    use curriculum::pipeline::eval::{evaluate, Acting};
    let hand = Hand::by_name("mpl").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let three: Vec<String> = ["thumb", "index", "middle"].map(String::from).to_vec();
    let mut rates = Vec::new();
    for name in ["mpl_e8_simultaneous", "mpl_e8_thumb_index"] {
        let from = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("checkpoints/examples/{name}.safetensors"));
        let ck = Checkpoint::load(&from).unwrap();
        let child = curriculum::surgery::graft_to_fingers(
            &ck,
            &hand,
            &three,
            curriculum::surgery::Init::Copy,
            "test",
            None,
        )
        .unwrap()
        .unwrap();
        let out = dir.path().join(format!("{name}+middle.safetensors"));
        child.save(&out, false).unwrap();
        let r = evaluate(
            &out,
            None,
            |t| {
                t.reward = RewardKind::AllDistalTouch;
                t.placement_radius = 0.005;
            },
            Acting::default(),
            8,
            5,
            2,
        )
        .unwrap();
        rates.push((r.mode, r.success_rate));
    }
    use curriculum::agent::config::ActionMode;
    assert_eq!(rates[0].0, ActionMode::Simultaneous);
    assert!(rates[0].1 >= 0.75, "simultaneous + copy: {rates:?}");
    assert_eq!(
        rates[1],
        (ActionMode::Single, 0.0),
        "single + copy: {rates:?}"
    );
}
