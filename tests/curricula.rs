//! Every shipped curriculum validates (real hand files, real models).
#[test]
fn shipped_curricula_validate() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("curricula");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "yaml") {
            curriculum::pipeline::spec::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 1);
}
