//! Ctrl-C and SIGTERM: the flag every training loop and the scheduler watch, and the
//! fault hooks the reliability tests use to stand in for a bug deep in a stage.
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by Ctrl-C / SIGTERM, or by a failing stage run; training loops stop at the next
/// step and write `latest`, and no new stage run starts.
pub static STOP: AtomicBool = AtomicBool::new(false);

pub fn stopping() -> bool {
    STOP.load(Ordering::SeqCst)
}

pub fn stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Install the Ctrl-C / SIGTERM handler once.
pub fn install_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                eprintln!("\nsecond interrupt: exiting now (the last checkpoint is intact)");
                std::process::exit(crate::error::code::INTERRUPTED);
            }
            eprintln!("\ninterrupt: stopping after the current step; each running stage resumes from its latest.safetensors, written at its last checkpoint or evaluation boundary ...");
        });
    });
}

/// The message of a panic payload (`&str` or `String`), for the error that replaces it.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// Test hook: `CURRICULUM_FAULT=KIND:STAGE:EPISODE`. Kinds: `panic` (stage STAGE panics
/// when episode EPISODE finishes: a panicking stage must end the run with an error, never
/// hang it) and `interrupt_eval` (a Ctrl-C arrives as the evaluation after that many
/// episodes starts).
pub fn fault(kind: &str, stage: &str) -> Option<u64> {
    let v = std::env::var("CURRICULUM_FAULT").ok()?;
    let mut it = v.splitn(3, ':');
    match (it.next(), it.next(), it.next()) {
        (Some(k), Some(s), Some(e)) if k == kind && s == stage => e.parse().ok(),
        _ => None,
    }
}
