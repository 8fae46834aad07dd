//! The user-facing error: a message and the exit code the process ends with. Every layer
//! may return it; it imports nothing of this crate.
//!
//! | code | meaning |
//! |---|---|
//! | 0 | done: everything asked for is up to date or finished |
//! | 1 | failed: a stage run or job failed (a bug, a simulation failure, a killed job) |
//! | 2 | bad input: a file, flag or folder the user can fix, the program's own state files (lock, job registry, proposals, metrics.csv) damaged included; the message names it |
//! | 3 | a stage ran but did not reach its `until` target (or was blocked by one that did not) |
//! | 130 | interrupted (Ctrl-C / SIGTERM); the run resumes from its checkpoints |

/// The exit codes above.
pub mod code {
    pub const OK: i32 = 0;
    pub const FAILED: i32 = 1;
    pub const BAD_INPUT: i32 = 2;
    pub const TARGET_NOT_MET: i32 = 3;
    pub const INTERRUPTED: i32 = 130;
}

/// An error that carries its exit code.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct Exit {
    pub code: i32,
    pub message: String,
}

/// An error with exit code `code`.
pub fn exit(code: i32, message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Exit {
        code,
        message: message.into(),
    })
}

/// A user-input error: exit code 2 with its message.
pub fn bad_input(e: impl std::fmt::Display) -> anyhow::Error {
    exit(code::BAD_INPUT, e.to_string())
}

/// The exit code an error ends the process with: its own, else 1.
pub fn code_of(e: &anyhow::Error) -> i32 {
    e.downcast_ref::<Exit>()
        .map(|x| x.code)
        .unwrap_or(code::FAILED)
}
