//! Surveys, not checks (ignored by default): docs/results.md quotes their output.
//! (The scripted lift per shape and start height is a normal test now: tests/survey.rs.)
//!     cargo test --release --test surveys -- --ignored --nocapture
mod common;
use common::{env, three_distal};
use curriculum::env::Task;

/// A survey (ignored by default): the shipped single-mode E8 net, grafted with the middle
/// finger (`copy`), acts greedily except that `A_middle_MCP:+` is forced at the listed
/// steps. Which injections give a lift with all three fingertips on the cube?
///     cargo test --release --test surveys -- --ignored --nocapture
#[test]
#[ignore]
fn survey_middle_presses_injected_into_the_grafted_single_mode_e8() {
    use curriculum::checkpoint::Checkpoint;
    use curriculum::env::task::RewardKind;
    use curriculum::env::Env;
    use curriculum::hand::Hand;
    let hand = Hand::by_name("mpl").unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("checkpoints/examples/mpl_e8_thumb_index.safetensors");
    let ck = Checkpoint::load(&path).unwrap();
    let three: Vec<String> = ["thumb", "index", "middle"].map(String::from).to_vec();
    let ck = curriculum::surgery::graft_to_fingers(
        &ck,
        &hand,
        &three,
        curriculum::surgery::Init::Copy,
        "survey",
        None,
    )
    .unwrap()
    .unwrap();
    let layout = ck.meta.layout.clone();
    let mut agent = curriculum::pipeline::nets::acting_agent(&ck, None, 1).unwrap();
    let task = Task {
        reward: RewardKind::AllDistalTouch,
        ..Task::default()
    };
    let mid = layout.output_index("A_middle_MCP:+").unwrap();
    let injections: [&[usize]; 7] = [
        &[],
        &[0],
        &[0, 1],
        &[0, 1, 2],
        &[0, 1, 2, 3],
        &[5, 6],
        &[10, 11, 12],
    ];
    for inject in injections {
        let mut e = env("mpl", &["thumb", "index", "middle"], &task, 7);
        let mut obs = vec![0.0; layout.n_inputs()];
        e.reset(&mut obs).unwrap();
        let mut t = 0;
        loop {
            let a = if inject.contains(&t) {
                mid
            } else {
                agent.act(&obs, None).actions[0][0]
            };
            let o = e.step(&[a], &mut obs).unwrap();
            t += 1;
            if o.done() {
                let d: Vec<String> = three_distal(&e).iter().map(|v| format!("{v:.1}")).collect();
                println!(
                    "middle+ at steps {inject:?}: {} after {t} steps, object z {:.3}, distal touch {d:?}",
                    if o.success { "three-fingertip lift" } else { "failed" },
                    e.object_pos()[2]
                );
                break;
            }
        }
    }
}
