//! A survey, not a check (ignored by default): which shapes can the scripted
//! close-then-lift controller lift with two and three fingers? docs/results.md (E10)
//! quotes its output:
//!     cargo test --release --test scripted_shapes -- --ignored --nocapture
mod common;
use common::{close_then_lift, env};
use curriculum::env::task::{ObjectChoice, ObjectSpec, Shape};
use curriculum::env::Task;

#[test]
#[ignore]
fn survey_scripted_lifts_per_shape() {
    let setups: [(&[&str], &[&str]); 3] = [
        (
            &["thumb", "index"],
            &["A_index_MCP:+", "A_thumb_MCP:+", "A_thumb_PIP:+"],
        ),
        (
            &["thumb", "index", "middle"],
            &[
                "A_index_MCP:+",
                "A_thumb_MCP:+",
                "A_thumb_PIP:+",
                "A_middle_MCP:+",
            ],
        ),
        (
            &["thumb", "index", "middle"],
            &[
                "A_index_MCP:+",
                "A_thumb_MCP:+",
                "A_middle_MCP:+",
                "A_thumb_DIP:+",
            ],
        ),
    ];
    for shape in [Shape::Cube, Shape::Cuboid, Shape::Sphere, Shape::Ellipsoid] {
        for (fingers, close) in setups {
            let mut row = Vec::new();
            for close_steps in [20, 30, 45, 60, 90] {
                let task = Task {
                    object: ObjectChoice::One(ObjectSpec::Shape(shape)),
                    ..Task::default()
                };
                let mut e = env("mpl", fingers, &task, 7);
                let o = close_then_lift(&mut e, close, close_steps);
                row.push(format!(
                    "{close_steps}: {} (z {:.3})",
                    if o.success { "lifted" } else { "failed" },
                    e.object_pos()[2]
                ));
            }
            println!(
                "{:<9} {} fingers, close {:?}: {}",
                shape.name(),
                fingers.len(),
                close,
                row.join(", ")
            );
        }
    }
}
