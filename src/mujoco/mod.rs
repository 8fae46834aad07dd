//! MuJoCo 2.2.2 through our own FFI: the only place in the crate with `unsafe`.
//! (being written)

#[derive(Debug, thiserror::Error)]
pub enum MjError {
    #[error("MuJoCo: {0}")]
    Fatal(String),
}
