//! `cargo xtask`: project automation (matklad's xtask pattern).
//!
//! `reproduce-tables` arrives with its issue; until then this binary only explains itself.

fn main() -> anyhow::Result<()> {
    let task = std::env::args().nth(1);
    anyhow::bail!("unknown task {task:?}: the reproduce-tables task is not implemented yet (see the README)")
}
