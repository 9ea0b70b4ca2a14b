//! `mann-demo`: the interactive app.
fn main() -> anyhow::Result<()> {
    anyhow::bail!("mann-demo is not built yet")
}
