//! Helpers shared by the cross-crate integration tests in `tests/tests/`:
//! the instruction-set scan of a binary ([`isa`]) and the fuzz smoke's
//! mutator ([`mutate`]). Helpers every crate's tests use (the shared data
//! folder, the trained model) are in `test-support`.

pub mod isa;
pub mod mutate;
