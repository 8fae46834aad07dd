//! `Layout`: the named inputs and outputs of a Q-network.
//!
//! The contract shared by the env (which fills the observation in input order and applies
//! outputs by name), the agent (which groups outputs per actuator), checkpoints (which
//! store the names) and surgery (which inserts/drops entries by name).
//!
//! Input names: `joint:<joint>`, `arm:z`, `arm:z_target` (the arm's z control, where the
//! hand file sets `observe_arm_target`), `touch:<sensor>`.
//! Output names: `<actuator>:<op>` with op `-`, `0`, `+` (3 ops) or `-`, `+` (2 ops).
//! All outputs of one actuator are contiguous, in op order.
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// The ops of one actuator, in output order.
pub fn op_names(ops: usize) -> &'static [&'static str] {
    match ops {
        2 => &["-", "+"],
        _ => &["-", "0", "+"],
    }
}

/// What an op does to the actuator's target: -1, 0 or +1 steps.
pub fn op_sign(op: &str) -> Option<f64> {
    match op {
        "-" => Some(-1.0),
        "0" => Some(0.0),
        "+" => Some(1.0),
        _ => None,
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LayoutError {
    #[error("layout: ops per actuator must be 2 or 3, got {0}")]
    BadOps(usize),
    #[error("layout: duplicate {kind} name `{name}`")]
    Duplicate { kind: &'static str, name: String },
    #[error("layout: output `{0}` is not of the form <actuator>:<op> with op in -,0,+")]
    BadOutput(String),
    #[error("layout: outputs of actuator `{0}` are not contiguous and complete")]
    BadGroup(String),
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Layout {
    /// Observation entries, in order.
    pub inputs: Vec<String>,
    /// Q-value outputs, in order, grouped per actuator.
    pub outputs: Vec<String>,
    /// Ops per actuator (2 or 3).
    pub ops: usize,
}

impl Layout {
    /// Build a layout from input names and actuator names; outputs are generated.
    pub fn new(inputs: Vec<String>, actuators: &[String], ops: usize) -> Result<Self, LayoutError> {
        if ops != 2 && ops != 3 {
            return Err(LayoutError::BadOps(ops));
        }
        let outputs = actuators
            .iter()
            .flat_map(|a| op_names(ops).iter().map(move |o| format!("{a}:{o}")))
            .collect();
        let l = Layout {
            inputs,
            outputs,
            ops,
        };
        l.validate()?;
        Ok(l)
    }

    /// Check names are unique and outputs form complete contiguous actuator groups.
    pub fn validate(&self) -> Result<(), LayoutError> {
        if self.ops != 2 && self.ops != 3 {
            return Err(LayoutError::BadOps(self.ops));
        }
        let mut seen = std::collections::HashSet::new();
        for n in &self.inputs {
            if !seen.insert(n.as_str()) {
                return Err(LayoutError::Duplicate {
                    kind: "input",
                    name: n.clone(),
                });
            }
        }
        seen.clear();
        for n in &self.outputs {
            if !seen.insert(n.as_str()) {
                return Err(LayoutError::Duplicate {
                    kind: "output",
                    name: n.clone(),
                });
            }
        }
        if !self.outputs.len().is_multiple_of(self.ops) {
            return Err(LayoutError::BadOutput(
                self.outputs.last().cloned().unwrap_or_default(),
            ));
        }
        for chunk in self.outputs.chunks(self.ops) {
            let (act, _) =
                split_output(&chunk[0]).ok_or_else(|| LayoutError::BadOutput(chunk[0].clone()))?;
            for (name, op) in chunk.iter().zip(op_names(self.ops)) {
                match split_output(name) {
                    Some((a, o)) if a == act && o == *op => {}
                    Some(_) => return Err(LayoutError::BadGroup(act.to_string())),
                    None => return Err(LayoutError::BadOutput(name.clone())),
                }
            }
        }
        Ok(())
    }

    pub fn n_inputs(&self) -> usize {
        self.inputs.len()
    }
    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }
    pub fn n_actuators(&self) -> usize {
        self.outputs.len() / self.ops
    }

    /// Actuator names, in output order.
    pub fn actuators(&self) -> Vec<String> {
        self.outputs
            .chunks(self.ops)
            .map(|c| {
                split_output(&c[0])
                    .map(|(a, _)| a.to_string())
                    .unwrap_or_default()
            })
            .collect()
    }

    /// Output index range of actuator group `g`.
    pub fn group(&self, g: usize) -> Range<usize> {
        g * self.ops..(g + 1) * self.ops
    }

    /// Actuator group of output `i`.
    pub fn group_of(&self, output: usize) -> usize {
        output / self.ops
    }

    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|n| n == name)
    }
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|n| n == name)
    }
    pub fn actuator_index(&self, actuator: &str) -> Option<usize> {
        self.actuators().iter().position(|a| a == actuator)
    }
}

/// `A_index_MCP:+` -> (`A_index_MCP`, `+`).
pub fn split_output(name: &str) -> Option<(&str, &str)> {
    let (a, o) = name.rsplit_once(':')?;
    op_sign(o)?;
    if a.is_empty() {
        return None;
    }
    Some((a, o))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_grouped_per_actuator() {
        let l = Layout::new(
            vec!["joint:a".into(), "arm:z".into()],
            &["A_a".into(), "A_z".into()],
            3,
        )
        .unwrap();
        assert_eq!(
            l.outputs,
            vec!["A_a:-", "A_a:0", "A_a:+", "A_z:-", "A_z:0", "A_z:+"]
        );
        assert_eq!(l.actuators(), vec!["A_a", "A_z"]);
        assert_eq!(l.group(1), 3..6);
        assert_eq!(l.group_of(4), 1);
        assert_eq!(l.output_index("A_z:+"), Some(5));
        let l2 = Layout::new(vec![], &["A_a".into()], 2).unwrap();
        assert_eq!(l2.outputs, vec!["A_a:-", "A_a:+"]);
    }

    #[test]
    fn bad_layouts_are_rejected() {
        assert_eq!(
            Layout::new(vec![], &["A".into()], 4).unwrap_err(),
            LayoutError::BadOps(4)
        );
        assert!(matches!(
            Layout::new(vec!["x".into(), "x".into()], &["A".into()], 3),
            Err(LayoutError::Duplicate { .. })
        ));
        let bad = Layout {
            inputs: vec![],
            outputs: vec!["A:-".into(), "B:0".into(), "A:+".into()],
            ops: 3,
        };
        assert_eq!(
            bad.validate().unwrap_err(),
            LayoutError::BadGroup("A".into())
        );
    }
}
