//! `inspect` of a network with NaN or infinite weights (a diverged run): it shows where
//! they are (tensor, counts), flagged as broken, as text, JSON and `--diff`; everything
//! that uses the network keeps refusing the file.
mod common;
use curriculum::checkpoint::{Checkpoint, Metadata};
use curriculum::hand::{Hand, ObsOptions};
use std::path::Path;

fn gripper_ck() -> Checkpoint {
    let hand = Hand::by_name("gripper").unwrap();
    let fingers = vec!["claw_left".to_string(), "claw_right".to_string()];
    let layout = hand.layout(&fingers, &ObsOptions::default(), 3).unwrap();
    let mut meta = Metadata::new(layout, vec![8], "gripper", fingers);
    meta.task = Some(
        serde_json::json!({"object": "sphere", "start_height": 0.15, "goal_height": 0.26, "steps": 20}),
    );
    Checkpoint::random(meta, &["q"], 3)
}

/// `ck` written as it is (`save` would refuse non-finite values).
fn write_raw(ck: &Checkpoint, p: &Path) {
    std::fs::write(p, ck.to_bytes().unwrap()).unwrap();
}

fn cli(args: &[&str]) -> (i32, String) {
    common::cli(args)
}

#[test]
fn inspect_shows_where_a_broken_network_is_broken() {
    let dir = tempfile::tempdir().unwrap();
    let good = gripper_ck();
    let mut bad = good.clone();
    {
        let w = bad.tensors.get_mut("q.1.weight").unwrap();
        w.data[3] = f32::NAN;
        w.data[5] = f32::INFINITY;
        w.data[6] = f32::NAN;
        bad.tensors.get_mut("q.0.bias").unwrap().data[0] = f32::NEG_INFINITY;
    }
    let (gp, bp) = (
        dir.path().join("good.safetensors"),
        dir.path().join("bad.safetensors"),
    );
    good.save(&gp, false).unwrap();
    write_raw(&bad, &bp);
    let (g, b) = (gp.to_str().unwrap(), bp.to_str().unwrap());

    // Text: flagged, each tensor with its counts.
    let (code, t) = cli(&["inspect", b]);
    assert_eq!(code, 0, "{t}");
    assert!(
        t.contains("BROKEN: 4 non-finite value(s) in 2 tensor(s)"),
        "{t}"
    );
    let row = t
        .lines()
        .find(|l| l.trim_start().starts_with("q.1.weight") && l.contains(" 3 "))
        .unwrap_or_else(|| panic!("{t}"));
    // tensor, non-finite, NaN, inf, of, first at
    let cells: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(
        &cells[..6],
        &[
            "q.1.weight",
            "3",
            "2",
            "1",
            &bad.tensors["q.1.weight"].data.len().to_string(),
            "3"
        ],
        "{row}"
    );
    assert!(t.contains("refuse this file"), "{t}");
    // A sound file says nothing of the kind.
    let (code, t) = cli(&["inspect", g]);
    assert_eq!(code, 0, "{t}");
    assert!(!t.contains("BROKEN"), "{t}");

    // JSON: still valid, with the same facts.
    let (code, js) = cli(&["inspect", b, "--json"]);
    assert_eq!(code, 0, "{js}");
    let v: serde_json::Value = serde_json::from_str(&js).unwrap_or_else(|e| panic!("{e}: {js}"));
    assert_eq!(v["broken"], true);
    let nf = v["non_finite"].as_array().unwrap();
    assert_eq!(nf.len(), 2);
    assert_eq!(nf[0]["tensor"], "q.0.bias");
    assert_eq!(
        (nf[0]["count"].as_u64(), nf[0]["inf"].as_u64()),
        (Some(1), Some(1))
    );
    assert_eq!(nf[1]["tensor"], "q.1.weight");
    assert_eq!(
        (nf[1]["nan"].as_u64(), nf[1]["first_index"].as_u64()),
        (Some(2), Some(3))
    );
    let (_, js) = cli(&["inspect", g, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&js).unwrap();
    assert_eq!(v["broken"], false);
    assert_eq!(v["non_finite"].as_array().unwrap().len(), 0);

    // --diff, both ways: the broken side is named, and the pairs that cannot be
    // compared are counted rather than dropped from the max.
    let (code, t) = cli(&["inspect", g, "--diff", b]);
    assert_eq!(code, 0, "{t}");
    assert!(t.contains(&format!("{b}:")) && t.contains("BROKEN"), "{t}");
    let q1 = t
        .lines()
        .find(|l| l.split_whitespace().next() == Some("q.1"))
        .unwrap_or_else(|| panic!("{t}"));
    assert!(q1.contains("3 (left out of the max)"), "{q1}");
    let (code, js) = cli(&["inspect", b, "--diff", g, "--json"]);
    assert_eq!(code, 0, "{js}");
    let v: serde_json::Value = serde_json::from_str(&js).unwrap_or_else(|e| panic!("{e}: {js}"));
    assert_eq!(v["broken"], true);
    assert_eq!(v["non_finite_a"].as_array().unwrap().len(), 2);
    assert_eq!(v["non_finite_b"].as_array().unwrap().len(), 0);
    assert_eq!(v["layers"][0]["non_finite_pairs"], 1);
    assert_eq!(v["layers"][1]["non_finite_pairs"], 3);
    assert!(v["layers"][1]["max_dw"].as_f64().unwrap().is_finite());

    // Everything that uses the network still refuses it.
    for args in [
        vec!["eval", b, "--episodes", "1"],
        vec!["graft", "--from", b, "--add", "claw_right"],
        vec![
            "render",
            b,
            "--out",
            dir.path().join("x.gif").to_str().unwrap(),
            "--steps",
            "2",
        ],
    ] {
        let (code, t) = cli(&args);
        assert_eq!(code, 2, "{args:?}: {t}");
        assert!(t.contains("non-finite"), "{args:?}: {t}");
    }
    assert!(!dir.path().join("x.gif").exists());
    assert!(Checkpoint::load(&bp).is_err());
    let loaded = Checkpoint::load_allowing_non_finite(&bp).unwrap();
    assert_eq!(
        loaded.non_finite(),
        vec![("q.0.bias".to_string(), 1), ("q.1.weight".to_string(), 3)]
    );
}
