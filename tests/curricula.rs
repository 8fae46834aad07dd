//! Every shipped curriculum validates (real hand files, real models), and so do the
//! experiment files docs/results.md quotes.
#[test]
fn shipped_curricula_validate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for (sub, at_least) in [("curricula", 3), ("docs/experiments", 2)] {
        let mut n = 0;
        for e in std::fs::read_dir(root.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "yaml") {
                curriculum::pipeline::spec::load(&p).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= at_least, "{sub}: {n} files");
    }
}

/// An experiment file that starts from a headline stage restates it; the stage must stay
/// the headline's (the same fingerprint, so the same network), or the comparison is not
/// of what the file says.
#[test]
fn experiment_files_restate_the_headline_stages_they_start_from() {
    use curriculum::pipeline::{plan::fingerprints, spec::load};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let fp = |file: &str, stage: &str| {
        let cur = load(&root.join(file)).unwrap_or_else(|e| panic!("{e}"));
        fingerprints(&cur)
            .into_iter()
            .find(|(name, ..)| name == stage)
            .unwrap_or_else(|| panic!("{file} has no stage {stage}"))
            .2
    };
    let restated = [
        ("docs/experiments/mpl_samplers.yaml", "e8_two_finger"),
        ("docs/experiments/e13_inits.yaml", "e8_two_finger"),
        ("docs/experiments/e13_inits.yaml", "e9_random_height"),
        ("docs/experiments/e13_inits.yaml", "e10_shapes"),
        ("docs/experiments/e13_inits.yaml", "e13_add_middle"),
        ("docs/experiments/e13_inits.yaml", "e14_three_finger"),
    ];
    for (file, stage) in restated {
        assert_eq!(
            fp(file, stage),
            fp("curricula/mpl_two_to_three.yaml", stage),
            "{file}'s {stage} is no longer the headline's"
        );
    }
}
