//! Placeholder crate root: this crate is filled by its own issue (see the workspace README); it exports nothing yet.
