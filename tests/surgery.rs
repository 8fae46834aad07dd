//! Surgery: property tests over random networks and states, and its bad input.
use curriculum::checkpoint::{Checkpoint, Metadata};
use curriculum::hand::{Hand, ObsOptions};
use curriculum::surgery::{apply, graft_to_fingers, Init, Plan, SurgeryError};
use rand::{Rng, SeedableRng};

fn f(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

fn net(hand: &Hand, fingers: &[&str], hidden: Vec<usize>, seed: u64) -> Checkpoint {
    let layout = hand.layout(&f(fingers), &ObsOptions::default(), 3).unwrap();
    let meta = Metadata::new(layout, hidden, hand.name(), f(fingers));
    Checkpoint::random(meta, &["q", "target", "adam.m", "adam.v"], seed)
}

fn plan(add: &[&str], init: Init) -> Plan {
    Plan {
        add: f(add),
        init,
        by: "test".into(),
        ..Plan::default()
    }
}

fn state(n: usize, rng: &mut impl Rng) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(-1.5..1.5)).collect()
}

/// The grafted net's input vector: parent's inputs by name, new inputs from `new_value`.
fn lift_state(
    parent: &Checkpoint,
    child: &Checkpoint,
    x: &[f32],
    new_value: impl Fn(&str) -> f32,
) -> Vec<f32> {
    child
        .meta
        .layout
        .inputs
        .iter()
        .map(|n| match parent.meta.layout.input_index(n) {
            Some(i) => x[i],
            None => new_value(n),
        })
        .collect()
}

#[test]
fn add_middle_copy_and_zero_preserve_old_outputs_and_copy_the_neighbour() {
    let hand = Hand::by_name("mpl").unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for trial in 0..12u64 {
        let hidden = vec![rng.gen_range(4..40), rng.gen_range(4..40)];
        let parent = net(&hand, &["thumb", "index"], hidden, trial);
        for init in [Init::Copy, Init::Zero] {
            let child = apply(&parent, &hand, &plan(&["middle_finger"], init)).unwrap();
            assert_eq!(
                (child.meta.layout.n_inputs(), child.meta.layout.n_outputs()),
                (21, 24)
            );
            for _ in 0..20 {
                let x = state(15, &mut rng);
                let x2 = lift_state(&parent, &child, &x, |_| 0.0);
                for prefix in ["q", "target"] {
                    let y = parent.forward(prefix, &x);
                    let y2 = child.forward(prefix, &x2);
                    for (i, name) in parent.meta.layout.outputs.iter().enumerate() {
                        let j = child.meta.layout.output_index(name).unwrap();
                        assert!(
                            (y[i] - y2[j]).abs() <= 1e-6,
                            "{init:?} {prefix} {name}: {} vs {}",
                            y[i],
                            y2[j]
                        );
                    }
                    for op in ["-", "0", "+"] {
                        let m = child
                            .meta
                            .layout
                            .output_index(&format!("A_middle_MCP:{op}"))
                            .unwrap();
                        let n = child
                            .meta
                            .layout
                            .output_index(&format!("A_index_MCP:{op}"))
                            .unwrap();
                        assert_eq!(y2[m], y2[n], "new output equals the neighbour's");
                    }
                }
            }
            // Adam moments of new entries start at zero.
            let w = &child.tensors["adam.m.0.weight"];
            let j = child.meta.layout.input_index("joint:middle_MCP").unwrap();
            assert!((0..w.shape[0]).all(|r| w.data[r * w.shape[1] + j] == 0.0));
            let last = child.meta.hidden.len();
            let b = &child.tensors[&format!("adam.v.{last}.bias")];
            let m = child.meta.layout.output_index("A_middle_MCP:+").unwrap();
            assert_eq!(b.data[m], 0.0);
        }
    }
}

#[test]
fn copy_mode_copies_the_neighbours_columns() {
    let hand = Hand::by_name("mpl").unwrap();
    let parent = net(&hand, &["thumb", "index"], vec![8, 8], 3);
    let child = apply(&parent, &hand, &plan(&["middle"], Init::Copy)).unwrap();
    let w0 = &parent.tensors["q.0.weight"];
    let w1 = &child.tensors["q.0.weight"];
    let (pi, ci) = (
        parent
            .meta
            .layout
            .input_index("touch:S_index_distal")
            .unwrap(),
        child
            .meta
            .layout
            .input_index("touch:S_middle_distal")
            .unwrap(),
    );
    for r in 0..8 {
        assert_eq!(w1.data[r * 21 + ci], w0.data[r * 15 + pi]);
    }
    let e = child.meta.lineage.last().unwrap();
    assert_eq!(
        (
            e.op.as_str(),
            e.finger.as_deref(),
            e.neighbour.as_deref(),
            e.init.as_deref()
        ),
        ("add", Some("middle"), Some("index"), Some("copy"))
    );
    assert_eq!(e.map["joint:middle_MCP"], "joint:index_MCP");
    assert_eq!(e.map["A_middle_MCP:+"], "A_index_MCP:+");
}

#[test]
fn split_preserves_outputs_when_new_inputs_mirror_the_neighbour() {
    let hand = Hand::by_name("mpl").unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for trial in 0..10u64 {
        let parent = net(
            &hand,
            &["thumb", "index"],
            vec![rng.gen_range(4..32), rng.gen_range(4..32)],
            100 + trial,
        );
        let child = apply(&parent, &hand, &plan(&["middle"], Init::Split)).unwrap();
        let map = child.meta.lineage[0].map.clone();
        for _ in 0..20 {
            let x = state(15, &mut rng);
            let x2 = lift_state(&parent, &child, &x, |n| {
                x[parent.meta.layout.input_index(&map[n]).unwrap()]
            });
            let (y, y2) = (parent.forward("q", &x), child.forward("q", &x2));
            for (i, name) in parent.meta.layout.outputs.iter().enumerate() {
                let j = child.meta.layout.output_index(name).unwrap();
                assert!(
                    (y[i] - y2[j]).abs() <= 1e-5,
                    "{name}: {} vs {}",
                    y[i],
                    y2[j]
                );
            }
        }
    }
}

#[test]
fn widen_preserves_outputs() {
    let hand = Hand::by_name("gripper").unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for trial in 0..10u64 {
        let (h0, h1) = (rng.gen_range(3..20), rng.gen_range(3..20));
        let parent = net(&hand, &["claw_left", "claw_right"], vec![h0, h1], trial);
        let p = Plan {
            widen: vec![
                (0, h0 + rng.gen_range(1..30)),
                (1, h1 + rng.gen_range(1..30)),
            ],
            seed: trial,
            by: "test".into(),
            ..Plan::default()
        };
        let child = apply(&parent, &hand, &p).unwrap();
        assert!(child.meta.hidden[0] > h0 && child.meta.hidden[1] > h1);
        for _ in 0..20 {
            let x = state(11, &mut rng);
            for prefix in ["q", "target"] {
                let (y, y2) = (parent.forward(prefix, &x), child.forward(prefix, &x));
                for (a, b) in y.iter().zip(&y2) {
                    assert!((a - b).abs() <= 1e-5, "{a} vs {b}");
                }
            }
        }
    }
}

#[test]
fn add_then_remove_gives_back_the_parent_exactly() {
    let hand = Hand::by_name("mpl").unwrap();
    for init in [Init::Copy, Init::Zero] {
        let parent = net(&hand, &["thumb", "index"], vec![12, 9], 7);
        let child = apply(&parent, &hand, &plan(&["middle"], init)).unwrap();
        let back = apply(
            &child,
            &hand,
            &Plan {
                remove: f(&["middle"]),
                by: "test".into(),
                ..Plan::default()
            },
        )
        .unwrap();
        assert_eq!(back.tensors, parent.tensors);
        assert_eq!(back.meta.layout, parent.meta.layout);
        assert_eq!(back.meta.lineage.len(), 2);
    }
}

#[test]
fn adding_two_fingers_chains_neighbours_and_the_loader_call_grafts_what_differs() {
    let hand = Hand::by_name("mpl").unwrap();
    let parent = net(&hand, &["thumb", "index"], vec![10, 10], 9);
    let child = apply(&parent, &hand, &plan(&["ring", "middle"], Init::Copy)).unwrap();
    assert_eq!(child.meta.fingers, f(&["thumb", "index", "middle", "ring"]));
    assert_eq!(
        child
            .meta
            .lineage
            .iter()
            .map(|e| e.finger.clone().unwrap())
            .collect::<Vec<_>>(),
        f(&["middle", "ring"])
    );
    let none = graft_to_fingers(
        &parent,
        &hand,
        &f(&["index", "thumb"]),
        Init::Copy,
        "loader",
        None,
    )
    .unwrap();
    assert!(none.is_none());
    let g = graft_to_fingers(
        &parent,
        &hand,
        &f(&["thumb", "index", "middle"]),
        Init::Copy,
        "loader s",
        Some("abc".into()),
    )
    .unwrap()
    .unwrap();
    assert_eq!(
        g.meta.layout,
        hand.layout(&f(&["thumb", "index", "middle"]), &ObsOptions::default(), 3)
            .unwrap()
    );
    assert_eq!(g.meta.lineage[0].by.as_deref(), Some("loader s"));
    assert_eq!(g.meta.parent_hash.as_deref(), Some("abc"));
}

#[test]
fn bad_surgery_requests_are_clear_errors() {
    let hand = Hand::by_name("mpl").unwrap();
    let parent = net(&hand, &["thumb", "index"], vec![6, 6], 1);
    let e = apply(&parent, &hand, &plan(&["sixth"], Init::Copy)).unwrap_err();
    assert!(e.to_string().contains("sixth"), "{e}");
    let e = apply(&parent, &hand, &plan(&["index_finger"], Init::Copy)).unwrap_err();
    assert!(
        matches!(e, SurgeryError::AlreadyPresent(ref x) if x == "index"),
        "{e}"
    );
    let e = apply(&parent, &hand, &plan(&["ring"], Init::Copy)).unwrap_err();
    assert!(
        matches!(e, SurgeryError::NoNeighbour { .. }),
        "ring needs middle: {e}"
    );
    let gripper = Hand::by_name("gripper").unwrap();
    let e = apply(&parent, &gripper, &plan(&["claw_right"], Init::Copy)).unwrap_err();
    assert!(matches!(e, SurgeryError::OtherHand { .. }), "{e}");
    let e = apply(
        &parent,
        &hand,
        &Plan {
            widen: vec![(5, 100)],
            ..Plan::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, SurgeryError::NoLayer { .. }), "{e}");
    let e = apply(
        &parent,
        &hand,
        &Plan {
            widen: vec![(0, 3)],
            ..Plan::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, SurgeryError::NotWider { .. }), "{e}");
}
