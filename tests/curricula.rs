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
