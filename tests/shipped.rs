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
