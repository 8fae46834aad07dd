//! Golden checkpoint tensor names and shapes, and typed import errors naming the tensor.
use curriculum::agent::{Agent, AgentConfig};
use curriculum::env::toy::ToyEnv;
use curriculum::env::Env;
use curriculum::nn::{Mlp, NnError};

#[test]
fn tensor_names_and_shapes_are_fixed() {
    let layout = ToyEnv::lift().layout().clone(); // 3 inputs, 6 outputs
    let mut cfg = AgentConfig {
        hidden: vec![5, 4],
        ..Default::default()
    };
    cfg.replay.capacity = 100;
    let agent = Agent::new(cfg.clone(), layout.clone(), 0).unwrap();
    let t = agent.export_tensors();
    let got: Vec<(String, Vec<usize>)> = t.iter().map(|(n, s, _)| (n.clone(), s.clone())).collect();
    let mut want = Vec::new();
    for p in ["q", "target", "adam.m", "adam.v"] {
        for (i, (o, inp)) in [(5, 3), (4, 5), (6, 4)].into_iter().enumerate() {
            want.push((format!("{p}.{i}.weight"), vec![o, inp]));
            want.push((format!("{p}.{i}.bias"), vec![o]));
        }
    }
    assert_eq!(got, want);
    assert_eq!(agent.adam().step, 0);
    // the online and target nets start equal
    assert_eq!(t[0].2, t[6].2);
    // a wrong shape names the tensor
    let mut bad = t.clone();
    bad[8].1 = vec![4, 6];
    let err = Agent::from_tensors(cfg.clone(), layout.clone(), &bad, 0, 0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("target.1.weight"), "{err}");
    let missing: Vec<_> = t
        .iter()
        .filter(|x| x.0 != "adam.v.2.bias")
        .cloned()
        .collect();
    let err = Agent::from_tensors(cfg, layout, &missing, 0, 0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("adam.v.2.bias"), "{err}");
    assert_eq!(
        Mlp::import_named("q", &t[..1], None).unwrap_err(),
        NnError::Missing("q.0.bias".into())
    );
}

#[test]
fn surgery_can_rebuild_from_raw_params() {
    let layout = ToyEnv::lift().layout().clone();
    let mut cfg = AgentConfig {
        hidden: vec![8],
        ..Default::default()
    };
    cfg.replay.capacity = 100;
    let agent = Agent::new(cfg, layout, 0).unwrap();
    let mut p = agent.online().layer_params();
    // insert a zero input column at position 1 of layer 0 ([out, in] row-major)
    let (o, i) = (p[0].outputs, p[0].inputs);
    let mut w = Vec::new();
    for r in 0..o {
        let row = &p[0].weight[r * i..(r + 1) * i];
        w.push(row[0]);
        w.push(0.0);
        w.extend_from_slice(&row[1..]);
    }
    p[0].weight = w;
    p[0].inputs = i + 1;
    let grown = Mlp::from_params(p).unwrap();
    assert_eq!(grown.sizes(), vec![4, 8, 6]);
    let x = [0.1f32, 0.2, 0.3];
    let xg = [0.1f32, 9.0, 0.2, 0.3];
    let (a, b) = (agent.online().forward(&x, 1), grown.forward(&xg, 1));
    assert!(
        a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-6),
        "{a:?} vs {b:?}"
    );
}
